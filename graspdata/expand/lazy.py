"""Lazy expansions: the file stores each base image once plus, per output sample, its base and affine map.

`GraspFile` hands reads of the image fields of such a file to `LazyView`, which renders them with the very
call the materialised writer uses (`graspdata.expand.base.render`, then the label maps from the stored
grasps), so both files read back bit-identically. Layout (root attribute `lazy` marks the file):

    /lazy/rgb, depth, depth_filled, instance_mask   (B, Hb, Wb[, 3])  the base images, in 64 x 64 tiles
    /lazy/base                                      (N,) int64        base of each sample
    /lazy/matrix                                    (N, 2, 3) float64 base pixels -> sample pixels
"""

from __future__ import annotations

import json
from typing import Any

import h5py
import numpy as np

from graspdata.errors import FormatError
from graspdata.expand.transform import WARPED_FIELDS, footprint, warp
from graspdata.format import SAMPLE_FIELDS, GraspFile, GraspWriter, _filters
from graspdata.labels import label_maps

LAZY_VERSION = 1
LABEL_FIELDS = ("quality", "angle", "width")
FIELDS = WARPED_FIELDS + LABEL_FIELDS
_INDEX_CHUNK = 4096
_TILE = 64  # a read decompresses only the tiles of the window it renders


def lazy_attr(base_size: tuple[int, int]) -> str:
    """The root attribute that marks a lazy file."""
    return json.dumps({"version": LAZY_VERSION, "fields": list(FIELDS), "base_size": list(base_size)})


class LazyView:
    """Renders the image fields of sample i of a lazy file on read."""

    fields = FIELDS

    def __init__(self, f: GraspFile):
        self.f = f
        spec = json.loads(f.attrs["lazy"])
        if spec.get("version") != LAZY_VERSION:
            raise FormatError(f"lazy layout version {spec.get('version')} is not supported", f.path)
        self._index: dict[str, np.ndarray] = {}

    def index(self) -> dict[str, np.ndarray]:
        """The small per-sample arrays a render needs, read once (numpy only: safe across fork)."""
        if not self._index:
            h5 = self.f.h5
            for name in ("lazy/base", "lazy/matrix", "grasps/offsets", "grasps/params", "grasps/positive"):
                self._index[name.split("/")[1]] = h5[name][:]
        return self._index

    def read(self, i: int, names: list[str]) -> dict[str, np.ndarray]:
        """The named fields (of FIELDS) of sample i."""
        out: dict[str, np.ndarray] = {}
        size = self.f.image_size
        warped = [name for name in names if name in WARPED_FIELDS]
        index = self.index()
        if warped:
            group = self.f.h5["lazy"]
            rows, cols, shifted = footprint(index["matrix"][i], size, group["rgb"].shape[1:3])
            for name in warped:
                out[name] = warp(name, group[name][index["base"][i], rows, cols], shifted, size)
        if any(name in LABEL_FIELDS for name in names):
            lo, hi = index["offsets"][i : i + 2]
            mode = self.f.attrs["quality_mode"]
            maps = label_maps(index["params"][lo:hi], index["positive"][lo:hi], size, mode)
            out.update({name: m for name, m in zip(LABEL_FIELDS, maps, strict=True) if name in names})
        return out

    def problems(self) -> list[str]:
        """Structural violations of the /lazy group (for graspdata validate)."""
        h5 = self.f.h5
        n = len(self.f)
        if "lazy" not in h5:
            return ["/lazy: missing"]
        group = h5["lazy"]
        found = []
        for name, shape in (("base", (n,)), ("matrix", (n, 2, 3))):
            if name not in group or group[name].shape != shape:
                found.append(f"/lazy/{name}: missing or not of shape {shape}")
        if found:
            return found
        bases = min((group[name].shape[0] for name in WARPED_FIELDS if name in group), default=0)
        found += [f"/lazy/{name}: missing" for name in WARPED_FIELDS if name not in group]
        index = group["base"][:]
        if n and (index.min() < 0 or index.max() >= bases):
            found.append(f"/lazy/base: index outside 0..{bases - 1}")
        return found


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

    def add_base(self, images: dict[str, np.ndarray]) -> int:
        """Store one base image; returns its index."""
        b = self.bases
        for name in WARPED_FIELDS:
            _append(self.group[name], images[name][None])
        self.bases += 1
        return b

    def add_outputs(self, base: int, matrices: list[np.ndarray]) -> None:
        _append(self.group["base"], np.full(len(matrices), base, np.int64))
        _append(self.group["matrix"], np.asarray(matrices, np.float64).reshape(-1, 2, 3))


def _append(ds: h5py.Dataset, rows: np.ndarray) -> None:
    n = ds.shape[0]
    ds.resize(n + len(rows), axis=0)
    ds[n:] = rows
