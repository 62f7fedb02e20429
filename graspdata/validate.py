"""Check every invariant of docs/FORMAT.md on a unified grasp file; returns the list of violations."""

from __future__ import annotations

import json
from collections.abc import Iterator
from datetime import datetime, timedelta
from pathlib import Path

import h5py
import numpy as np
from tqdm import tqdm

from graspdata.format import (
    DEPTH_KINDS,
    FORMAT_VERSION,
    GRASP_FIELDS,
    ROOT_ATTRS,
    SAMPLE_FIELDS,
    STR,
    GraspFile,
)
from graspdata.geometry import angle_bin, angle_diff, corners_to_params
from graspdata.labels import QUALITY_MODES, label_maps

MAX_PER_CHECK = 20
PIXEL_TOL = 1e-2
ANGLE_TOL = 1e-3


def validate_file(path: str | Path, progress: bool = False) -> list[str]:
    """All violations found in the file at `path` (empty when it is valid)."""
    with GraspFile(path) as f:
        return list(_Checker(f, progress).run())


class _Checker:
    def __init__(self, f: GraspFile, progress: bool):
        self.f = f
        self.h5 = f.h5
        self.progress = progress
        self.counts: dict[str, int] = {}

    def run(self) -> Iterator[str]:
        for check in (
            self.root,
            self.sample_arrays,
            self.grasp_arrays,
            self.per_sample,
            self.annotations,
            self.splits,
            self.log,
        ):
            for problem in check():
                yield from self._capped(check.__name__, problem)
            if (check in (self.sample_arrays, self.grasp_arrays) and self.counts) or not self.size_ok:
                return  # the per-sample checks need sound arrays and an image size

    @property
    def size_ok(self) -> bool:
        size = self.f.attrs.get("image_size")
        return isinstance(size, list) and len(size) == 2 and all(isinstance(x, int) and x > 0 for x in size)

    def _capped(self, check: str, problem: str) -> Iterator[str]:
        n = self.counts.get(check, 0) + 1
        self.counts[check] = n
        if n <= MAX_PER_CHECK:
            yield problem
        elif n == MAX_PER_CHECK + 1:
            yield f"{check}: more violations not listed"

    def root(self) -> Iterator[str]:
        attrs = self.h5.attrs
        for key in ROOT_ATTRS:
            if key not in attrs:
                yield f"/: missing attribute {key!r}"
        if attrs.get("format_version") != FORMAT_VERSION:
            yield f"/: format_version is {attrs.get('format_version')}, expected {FORMAT_VERSION}"
        if self.f.attrs.get("depth_kind") not in DEPTH_KINDS:
            yield f"/: depth_kind {self.f.attrs.get('depth_kind')!r} not one of {DEPTH_KINDS}"
        if self.f.attrs.get("quality_mode") not in QUALITY_MODES:
            yield f"/: quality_mode {self.f.attrs.get('quality_mode')!r} not one of {QUALITY_MODES}"
        if "angle_bins" in attrs and attrs["angle_bins"] != 180:
            yield f"/: angle_bins is {attrs.get('angle_bins')}, expected 180"
        yield from self._root_values()

    def _root_values(self) -> Iterator[str]:
        """image_size, created, producer and sources hold what FORMAT.md says (when present)."""
        attrs = self.h5.attrs
        if "image_size" in attrs and not self.size_ok:
            yield f"/: image_size must be [H, W], two positive integers, not {self.f.attrs['image_size']!r}"
        if "created" in attrs and not _utc_iso(self.f.attrs["created"]):
            yield f"/: created {self.f.attrs['created']!r} is not a UTC ISO 8601 time"
        if "producer" in attrs and not _text(self.f.attrs["producer"]):
            yield "/: producer must be a non-empty string"
        if "sources" in attrs:
            yield from _source_problems(attrs["sources"])

    def sample_arrays(self) -> Iterator[str]:
        samples = self.h5["samples"]
        n = samples["id"].shape[0] if "id" in samples else 0
        h, w = self.f.image_size
        lazy = self.f.lazy
        if lazy:
            yield from lazy.problems()
        for name, (dtype, shape_fn, _) in SAMPLE_FIELDS.items():
            if lazy and name in lazy.fields:
                continue
            if name not in samples:
                yield f"/samples/{name}: missing"
                continue
            ds = samples[name]
            expected = (n, *shape_fn(h, w))
            if ds.shape != expected:
                yield f"/samples/{name}: shape {ds.shape}, expected {expected}"
            if not _same_dtype(ds.dtype, dtype):
                yield f"/samples/{name}: dtype {ds.dtype}, expected {np.dtype(dtype)}"
        for name, ds in samples.items():
            if name not in SAMPLE_FIELDS and ds.shape[:1] != (n,):
                yield f"/samples/{name}: first axis {ds.shape[:1]}, expected ({n},)"
        yield from self._field_attributes()
        ids = self.f.ids
        if len(set(ids)) != len(ids):
            yield "/samples/id: ids are not unique"
        if any(not s for s in ids):
            yield "/samples/id: empty id"

    def _field_attributes(self) -> Iterator[str]:
        """depth's units ("m") and instance_mask's method (any name), where the arrays are (/lazy if lazy)."""
        for name, key in (("depth", "units"), ("instance_mask", "method")):
            path = next((p for p in (f"samples/{name}", f"lazy/{name}") if p in self.h5), None)
            value = None if path is None else _decode_attr(self.h5[path].attrs.get(key))
            if path is not None and not (value == "m" if key == "units" else _text(value)):
                yield f"/{path}: attribute {key!r} is {value!r}"

    def grasp_arrays(self) -> Iterator[str]:
        g = self.h5["grasps"]
        n = len(self.f)
        offsets = g["offsets"][:] if "offsets" in g else np.zeros(0)
        if offsets.shape != (n + 1,):
            yield f"/grasps/offsets: shape {offsets.shape}, expected ({n + 1},)"
            return
        if offsets[0] != 0 or np.any(np.diff(offsets) < 0):
            yield "/grasps/offsets: must start at 0 and never decrease"
        m = int(offsets[-1])
        for name, (dtype, shape) in GRASP_FIELDS.items():
            if name not in g:
                yield f"/grasps/{name}: missing"
            elif g[name].shape != (m, *shape):
                yield f"/grasps/{name}: shape {g[name].shape}, expected {(m, *shape)}"
            elif not _same_dtype(g[name].dtype, dtype):
                yield f"/grasps/{name}: dtype {g[name].dtype}, expected {np.dtype(dtype)}"
        if "params" in g and g["params"].shape == (m, 5):
            yield from self._grasp_values(g)

    def _grasp_values(self, g: h5py.Group) -> Iterator[str]:
        stored = g["params"][:]
        params = stored.astype(np.float64)
        derived = corners_to_params(g["corners"][:])
        theta = params[:, 2]
        checks = {
            "theta outside [0, pi)": (theta < 0) | (theta >= np.pi),
            "negative or non-finite opening/jaw": ~(
                np.isfinite(params[:, 3:]).all(1) & (params[:, 3:] >= 0).all(1)
            ),
            "centre differs from corners": np.abs(derived[:, :2] - params[:, :2]).max(1, initial=0)
            > PIXEL_TOL,
            "opening/jaw differ from corners": np.abs(derived[:, 3:] - params[:, 3:]).max(1, initial=0)
            > PIXEL_TOL + 1e-5 * params[:, 3:].max(1, initial=0),
            "theta differs from corners": (angle_diff(derived[:, 2], theta) > ANGLE_TOL)
            & (derived[:, 3] > 1e-3),
            "angle_bin differs from theta": g["angle_bin"][:] != angle_bin(stored[:, 2]),
            "non-finite score": ~np.isfinite(g["score"][:]),
            "instance below -1": g["instance"][:] < -1,
        }
        for what, bad in checks.items():
            for i in np.flatnonzero(bad)[:MAX_PER_CHECK]:
                yield f"/grasps {i}: {what} (params {np.round(params[i], 4).tolist()})"

    def per_sample(self) -> Iterator[str]:
        size = self.f.image_size
        mode = self.f.attrs.get("quality_mode", "full")
        fields = ("depth", "depth_filled", "quality", "angle", "width")
        ids = self.f.ids
        for i in tqdm(range(len(self.f)), desc="validate", unit="sample", disable=not self.progress):
            arrays = self.f.read(i, fields)
            grasps = self.f.grasps(i)
            sid = f"sample {i} ({ids[i]})"
            depth = arrays["depth"]
            if np.any(depth[np.isfinite(depth)] < 0) or np.isinf(depth).any():
                yield f"{sid}: depth has negative or infinite values"
            if not np.isfinite(arrays["depth_filled"]).all():
                yield f"{sid}: depth_filled has holes"
            expected = label_maps(grasps.params, grasps.positive, size, mode)
            for name, want in zip(("quality", "angle", "width"), expected, strict=True):
                if not np.array_equal(arrays[name], want):
                    yield f"{sid}: /samples/{name} differs from the label drawn from its grasps ({mode})"

    def splits(self) -> Iterator[str]:
        n = len(self.f)
        for name, parts in self.f.splits().items():
            seen: dict[int, str] = {}
            for part, index in parts.items():
                if index.dtype.kind not in "iu":
                    yield f"/splits/{name}/{part}: not an integer array"
                    continue
                if index.size and (index.min() < 0 or index.max() >= n):
                    yield f"/splits/{name}/{part}: index outside 0..{n - 1}"
                if len(np.unique(index)) != len(index):
                    yield f"/splits/{name}/{part}: repeated index"
                for k in index.tolist():
                    if k in seen and seen[k] != part:
                        yield f"/splits/{name}: sample {k} is in both {seen[k]} and {part}"
                        break
                    seen[k] = part

    def annotations(self) -> Iterator[str]:
        group = self.h5.get("annotations")
        if group is None:
            return
        n = len(self.f)
        for name, dtype, kind in (
            ("reviewed", np.bool_, "bool"),
            ("flagged", np.bool_, "bool"),
            ("note", STR, "str"),
        ):
            if name in group and group[name].shape != (n,):
                yield f"/annotations/{name}: shape {group[name].shape}, expected ({n},)"
            if name in group and not _same_dtype(group[name].dtype, dtype):
                yield f"/annotations/{name}: dtype {group[name].dtype}, expected {kind}"
        log = group.get("log")
        if log is not None and len({ds.shape for ds in log.values()}) > 1:
            yield "/annotations/log: its arrays differ in length"

    def log(self) -> Iterator[str]:
        if "log" not in self.h5:
            yield "/log: missing"
        elif not _same_dtype(self.h5["log"].dtype, STR):
            yield "/log: must be strings"


def _source_problems(raw) -> Iterator[str]:
    """The `sources` attribute: JSON text of a list of objects, each naming its kind."""
    raw = _decode_attr(raw)
    if not isinstance(raw, str):
        yield f"/: sources must be JSON text, not {type(raw).__name__}"
        return
    try:
        sources = json.loads(raw)
    except ValueError as exc:
        yield f"/: sources is not valid JSON ({exc})"
        return
    if not isinstance(sources, list):
        yield f"/: sources must be a JSON list, not {type(sources).__name__}"
        return
    for i, source in enumerate(sources):
        if not (isinstance(source, dict) and _text(source.get("kind"))):
            yield f"/: sources[{i}] must be an object with a 'kind' string"


def _utc_iso(value) -> bool:
    try:
        return datetime.fromisoformat(value).utcoffset() == timedelta(0)
    except (TypeError, ValueError):
        return False


def _decode_attr(value):
    return value.decode() if isinstance(value, bytes) else value


def _text(value) -> bool:
    return isinstance(value, str) and bool(value)


def _same_dtype(actual: np.dtype, expected) -> bool:
    if expected is STR:
        return h5py.check_string_dtype(actual) is not None
    return np.dtype(actual) == np.dtype(expected)
