"""Lazy files (`graspdata expand --lazy`): the layout, and reading their rendered fields.

A lazy file stores each base image once plus, per output sample, its base and affine map; `GraspFile` hands
reads of the rendered fields to `LazyView`, which renders them through `graspdata.render.render`, the call
the materialised writer uses, so both files read back bit-identically. Layout (root attribute `lazy` marks the
file; `graspdata.expand.lazy` writes it):

    /lazy/rgb, depth, depth_filled, instance_mask   (B, Hb, Wb[, 3])  the base images, in 64 x 64 tiles
    /lazy/to_base                                   (B, 2, 3) float64 source pixels -> base pixels
    /lazy/base                                      (N,) int64        base of each sample
    /lazy/matrix                                    (N, 2, 3) float64 base pixels -> sample pixels

A view holds no per-sample table: each read takes its sample's base, map and rectangles through the file's
bounded per-process row cache (`graspdata.rowcache`), and the base tiles through a bounded `ImageCache`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import cv2
import h5py
import numpy as np

from graspdata.errors import FormatError, GraspDataError
from graspdata.imagecache import ImageCache
from graspdata.labels import label_maps
from graspdata.render import (
    FIELD_WARPS,
    LABEL_FIELDS,
    RENDERED_FIELDS,
    WARPED_FIELDS,
    border_value,
    carry_grasps,
    compose,
    render,
)
from graspdata.sample import Grasps

LAZY_VERSION = 1
FIELDS = RENDERED_FIELDS
CHECKED_SAMPLES = 8  # samples whose rendering `problems` compares with independent renders
GREY_TOL = 1.0  # rgb levels a whole-base warp may differ from the windowed one (OpenCV's fixed point)
DEPTH_TOL = 1e-3  # metres, the same for depth_filled
FLIP_FRACTION = 0.01  # pixels a nearest-neighbour field may take from a neighbour for the same reason


class GraspFile(Protocol):
    """What a view needs of its reader (graspdata.format.GraspFile, which sits above this module)."""

    path: Path
    attrs: dict[str, Any]
    image_size: tuple[int, int]
    h5: h5py.File

    def __len__(self) -> int: ...
    def rows(self, name: str, lo: int, hi: int) -> np.ndarray: ...
    def grasps(self, i: int) -> Grasps: ...
    def read(self, i: int, fields: Sequence[str]) -> dict[str, Any]: ...
    def close(self) -> None: ...


def lazy_attr(base_size: tuple[int, int]) -> str:
    """The root attribute that marks a lazy file."""
    return json.dumps({"version": LAZY_VERSION, "fields": list(FIELDS), "base_size": list(base_size)})


class LazyView:
    """Renders the image and label fields of sample i of a lazy file on read (one view per process)."""

    fields = FIELDS

    def __init__(self, f: GraspFile):
        self.f = f
        spec = json.loads(f.attrs["lazy"])
        if spec.get("version") != LAZY_VERSION:
            raise FormatError(f"lazy layout version {spec.get('version')} is not supported", f.path)
        self.images = ImageCache(f.h5)
        self.base_size = tuple(f.h5["lazy/rgb"].shape[1:3]) if "lazy/rgb" in f.h5 else (0, 0)

    def base(self, i: int) -> tuple[int, np.ndarray]:
        """The base index of sample i and its (2, 3) map from base to sample pixels."""
        return int(self.f.rows("lazy/base", i, i + 1)[0]), self.f.rows("lazy/matrix", i, i + 1)[0]

    def rectangles(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The params and positive flags of sample i's grasps (all its label maps need)."""
        lo, hi = self.f.rows("grasps/offsets", i, i + 2).tolist()
        return self.f.rows("grasps/params", lo, hi), self.f.rows("grasps/positive", lo, hi)

    def read(self, i: int, names: list[str]) -> dict[str, np.ndarray]:
        """The named fields (of FIELDS) of sample i."""
        b, matrix = self.base(i)
        rectangles = self.rectangles(i) if any(name in LABEL_FIELDS for name in names) else None
        return render(
            lambda name, rows, cols: self.images.window(f"lazy/{name}", b, rows, cols),
            names,
            matrix,
            self.f.image_size,
            self.base_size,
            rectangles,
            self.f.attrs["quality_mode"],
        )

    def problems(self) -> list[str]:
        """Violations of the /lazy group, then of a few samples' rendering (for graspdata validate)."""
        return self._structure() or self._rendering()

    def _structure(self) -> list[str]:
        h5 = self.f.h5
        n = len(self.f)
        if "lazy" not in h5:
            return ["/lazy: missing"]
        group = h5["lazy"]
        found = []
        for name, shape in (("base", (n,)), ("matrix", (n, 2, 3))):
            if name not in group or group[name].shape != shape:
                found.append(f"/lazy/{name}: missing or not of shape {shape}")
        found += [f"/lazy/{name}: missing" for name in WARPED_FIELDS if name not in group]
        if found:
            return found
        bases = min(group[name].shape[0] for name in WARPED_FIELDS)
        if "to_base" in group and group["to_base"].shape != (bases, 2, 3):
            found.append(f"/lazy/to_base: not of shape {(bases, 2, 3)}")
        index = group["base"][:]
        if n and (index.min() < 0 or index.max() >= bases):
            found.append(f"/lazy/base: index outside 0..{bases - 1}")
        return found

    def _rendering(self) -> list[str]:
        """A few samples' rendering against independent renders (see docs/FORMAT.md, lazy files)."""
        n = len(self.f)
        picks = np.unique(np.linspace(0, n - 1, min(n, CHECKED_SAMPLES)).round().astype(int)).tolist()
        source = _source_file(self.f)
        found = []
        for i in picks:
            got = self.read(i, list(FIELDS))
            found += [f"sample {i}: {p}" for p in self._image_problems(i, got)]
            if source is not None:
                found += [f"sample {i}: {p}" for p in self._source_problems(i, got, source)]
        if source is not None:
            source.close()
        return found

    def _image_problems(self, i: int, got: dict[str, np.ndarray]) -> list[str]:
        """The rendered image fields against a plain cv2.warpAffine of the whole stored base."""
        b, matrix = self.base(i)
        h, w = self.f.image_size
        found = []
        for name in WARPED_FIELDS:
            base = self.f.h5["lazy"][name][b]
            interp, _, border, value = FIELD_WARPS[name]
            want = cv2.warpAffine(
                base, matrix, (w, h), flags=interp, borderMode=border, borderValue=border_value(base, value)
            )
            if not _close(name, got[name], want):
                found.append(f"rendered {name} differs from the base warped by /lazy/matrix")
        return found

    def _source_problems(self, i: int, got: dict[str, np.ndarray], source: GraspFile) -> list[str]:
        """The label maps against the source sample's rectangles moved through the stored maps; a base that is
        the source image itself (identity /lazy/to_base) against that image."""
        samples = self.f.h5["samples"]
        b, matrix = self.base(i)
        s = int(samples["source_index"][i])
        grasps = source.grasps(s)
        ynet = "source_grasp" in samples
        if ynet:
            grasps = grasps.select([int(samples["source_grasp"][i])])
        to_base = self.f.h5["lazy/to_base"][b] if "to_base" in self.f.h5["lazy"] else np.eye(2, 3)
        size = self.f.image_size
        moved, _ = carry_grasps(grasps, compose(matrix, to_base), size, keep_outside=ynet)
        want = label_maps(moved.params, moved.positive, size, self.f.attrs["quality_mode"])
        found = [
            f"rendered {name} differs from the source file's grasps moved through /lazy/matrix"
            for name, m in zip(LABEL_FIELDS, want, strict=True)
            if not np.array_equal(got[name], m)
        ]
        if np.array_equal(to_base, np.eye(2, 3)) and self.base_size == source.image_size:
            stored = source.read(s, WARPED_FIELDS)
            found += [
                f"base {name} differs from the source file's sample {s}"
                for name in WARPED_FIELDS
                if stored[name].tobytes() != self.f.h5["lazy"][name][b].tobytes()
            ]
        return found


def _close(name: str, got: np.ndarray, want: np.ndarray) -> bool:
    """Equal up to OpenCV's fixed-point rounding: one grey level, a millimetre, or a rare neighbour's value."""
    if name == "rgb":
        return bool(np.all(np.abs(got.astype(np.int16) - want) <= GREY_TOL))
    if name == "depth_filled":
        return bool(np.all(np.abs(got - want) <= DEPTH_TOL))
    same = (got == want) | (np.isnan(got) & np.isnan(want)) if got.dtype.kind == "f" else got == want
    return bool(np.count_nonzero(~same) <= FLIP_FRACTION * same.size)


def _source_file(f: GraspFile) -> GraspFile | None:
    """The file the expansion was made from, when it still opens and holds the samples it was made from."""
    expansion: dict[str, Any] = json.loads(f.attrs.get("expansion", "{}"))
    name = expansion.get("source_file")
    if not name or not len(f) or "source_index" not in f.h5["samples"]:
        return None
    first = f.read(0, ("id", "source_index"))
    for path in dict.fromkeys((Path(name), f.path.parent / Path(name).name)):
        try:
            source = type(f)(path)
        except GraspDataError:
            continue
        index = int(first["source_index"])
        if (
            len(source) == expansion.get("source_samples")
            and index < len(source)
            and first["id"].startswith(source.read(index, ("id",))["id"] + "/")
        ):
            return source
        source.close()
    return None
