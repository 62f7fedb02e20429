"""Writing lazy expansions: each base image once, then per output sample its base index and affine map.

The layout, and the reader that renders such files, are `graspdata.lazyfile` (below the reader and this
package); the rendering both use is `graspdata.render.render`, so a lazy file reads back bit-identically to
the materialised one.
"""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

from graspdata.format import SAMPLE_FIELDS, GraspWriter, _filters
from graspdata.render import WARPED_FIELDS

_INDEX_CHUNK = 1024  # rows per chunk of the per-sample index: a random read inflates one
_TILE = 64  # a read decompresses only the tiles of the window it renders


class LazyStore:
    """Writes the /lazy group next to a GraspWriter that omits the rendered fields."""

    def __init__(self, writer: GraspWriter, base_size: tuple[int, int], mask_method: str):
        self.group = writer.h5.create_group("lazy")
        h, w = base_size
        for name in WARPED_FIELDS:
            dtype, shape_fn, _ = SAMPLE_FIELDS[name]
            shape = shape_fn(h, w)
            tile = (1, min(h, _TILE), min(w, _TILE), *shape[2:])
            self._create(name, dtype, shape, tile, writer.compression)
        self.group["instance_mask"].attrs["method"] = mask_method
        self.group["depth"].attrs["units"] = "m"
        self._create("to_base", np.float64, (2, 3), (_INDEX_CHUNK, 2, 3), writer.compression)
        self._create("base", np.int64, (), (_INDEX_CHUNK,), writer.compression)
        self._create("matrix", np.float64, (2, 3), (_INDEX_CHUNK, 2, 3), writer.compression)
        self.bases = 0

    def _create(self, name: str, dtype: Any, shape: tuple, chunks: tuple, compression: str) -> None:
        self.group.create_dataset(
            name,
            shape=(0, *shape),
            maxshape=(None, *shape),
            dtype=dtype,
            chunks=chunks,
            **_filters(dtype, compression, name),
        )

    def add_base(self, images: dict[str, np.ndarray], to_base: np.ndarray) -> int:
        """Store one base image and its map from source pixels; returns its index."""
        b = self.bases
        for name in WARPED_FIELDS:
            _append(self.group[name], images[name][None])
        _append(self.group["to_base"], np.asarray(to_base, np.float64)[None])
        self.bases += 1
        return b

    def add_outputs(self, base: int, matrices: list[np.ndarray]) -> None:
        _append(self.group["base"], np.full(len(matrices), base, np.int64))
        _append(self.group["matrix"], np.asarray(matrices, np.float64).reshape(-1, 2, 3))


def _append(ds: h5py.Dataset, rows: np.ndarray) -> None:
    n = ds.shape[0]
    ds.resize(n + len(rows), axis=0)
    ds[n:] = rows
