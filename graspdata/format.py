"""The unified HDF5 grasp format, version 1: a streaming writer and a lazy, fork-safe reader.

docs/FORMAT.md is the normative description; `graspdata.validate` checks its invariants.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from graspdata import __version__
from graspdata.chunks import write_rows
from graspdata.errors import FormatError, GraspDataError
from graspdata.sample import _GRASP_FIELDS, Grasps, Sample

FORMAT_NAME = "graspdata"
FORMAT_VERSION = 1
DEPTH_KINDS = ("camera_z", "range")
STR = h5py.string_dtype("utf-8")

# name -> (dtype, per-sample shape given (H, W), kind). kind: image (one chunk per sample) or small.
SAMPLE_FIELDS: dict[str, tuple[Any, Any, str]] = {
    "id": (STR, lambda h, w: (), "small"),
    "object_id": (STR, lambda h, w: (), "small"),
    "source": (STR, lambda h, w: (), "small"),
    "rgb": (np.uint8, lambda h, w: (h, w, 3), "image"),
    "depth": (np.float32, lambda h, w: (h, w), "image"),
    "depth_filled": (np.float32, lambda h, w: (h, w), "image"),
    "instance_mask": (np.uint16, lambda h, w: (h, w), "image"),
    "quality": (np.uint8, lambda h, w: (h, w), "image"),
    "angle": (np.uint8, lambda h, w: (h, w), "image"),
    "width": (np.float16, lambda h, w: (h, w), "image"),
    "camera_K": (np.float32, lambda h, w: (3, 3), "small"),
    "camera_pose": (np.float32, lambda h, w: (4, 4), "small"),
}
GRASP_FIELDS: dict[str, tuple[Any, tuple[int, ...]]] = {
    "params": (np.float32, (5,)),
    "corners": (np.float32, (4, 2)),
    "positive": (np.bool_, ()),
    "angle_bin": (np.uint8, ()),
    "instance": (np.int32, ()),
    "score": (np.float32, ()),
}
COMPRESSIONS = ("gzip", "lzf")
_SMALL_CHUNK = 1024


def _filters(dtype: Any, compression: str) -> dict[str, Any]:
    opts: dict[str, Any] = {"compression": compression}
    if compression == "gzip":
        opts["compression_opts"] = 1
    if np.dtype(dtype).itemsize > 1 and np.dtype(dtype).kind in "fiu":
        opts["shuffle"] = True
    return opts


def temporary_path(path: Path) -> Path:
    """Where an output is written until it is complete (never mistaken for a finished file)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


class GraspWriter:
    """Streams samples into a new file at a temporary name; renamed into place only by a clean `close()`.

    Use as a context manager: an exception (or Ctrl-C) inside the block removes the temporary file and
    leaves nothing at `path`. Fields named in `omit` are not stored under /samples (a lazy file, whose
    reader renders them; see graspdata.expand.lazy).
    """

    def __init__(
        self,
        path: str | Path,
        image_size: tuple[int, int],
        *,
        depth_kind: str,
        quality_mode: str = "full",
        sources: list[dict] | None = None,
        instance_mask_method: str = "none",
        compression: str = "gzip",
        attrs: dict[str, Any] | None = None,
        omit: tuple[str, ...] = (),
    ):
        if depth_kind not in DEPTH_KINDS:
            raise ValueError(f"depth_kind must be one of {DEPTH_KINDS}, not {depth_kind!r}")
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {COMPRESSIONS}, not {compression!r}")
        self.path = Path(path)
        self.tmp = temporary_path(self.path)
        self.size = (int(image_size[0]), int(image_size[1]))
        self.compression = compression
        self.omit = tuple(omit)
        self.n = 0
        self.m = 0
        self._log: list[str] = []
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.h5 = h5py.File(self.tmp, "w")
        except OSError as exc:
            raise GraspDataError(f"cannot write output ({exc.strerror or exc})", self.path) from None
        root = self.h5.attrs
        root["format"] = FORMAT_NAME
        root["format_version"] = FORMAT_VERSION
        root["created"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        root["producer"] = f"graspkit {__version__}"
        root["image_size"] = np.asarray(self.size, np.int64)
        root["depth_kind"] = depth_kind
        root["quality_mode"] = quality_mode
        root["angle_bins"] = 180
        root["sources"] = json.dumps(sources or [])
        for key, value in (attrs or {}).items():
            root[key] = value
        self._create_datasets(instance_mask_method)

    def _create_datasets(self, instance_mask_method: str) -> None:
        h, w = self.size
        samples = self.h5.create_group("samples")
        for name, (dtype, shape_fn, kind) in SAMPLE_FIELDS.items():
            if name not in self.omit:
                self._create(samples, name, dtype, shape_fn(h, w), kind)
        for name, key, value in (("instance_mask", "method", instance_mask_method), ("depth", "units", "m")):
            if name in samples:
                samples[name].attrs[key] = value
        grasps = self.h5.create_group("grasps")
        grasps.create_dataset("offsets", data=np.zeros(1, np.int64), maxshape=(None,), chunks=(4096,))
        for name, (dtype, shape) in GRASP_FIELDS.items():
            grasps.create_dataset(
                name,
                shape=(0, *shape),
                maxshape=(None, *shape),
                dtype=dtype,
                chunks=(4096, *shape),
                **_filters(dtype, self.compression),
            )
        self.h5.create_group("splits")
        self._offsets = [0]

    def _create(self, group: h5py.Group, name: str, dtype: Any, shape: tuple, kind: str) -> None:
        chunk = (1, *shape) if kind == "image" else (_SMALL_CHUNK, *shape)
        opts = {} if dtype is STR else _filters(dtype, self.compression)
        group.create_dataset(
            name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=chunk, **opts
        )

    def __enter__(self) -> GraspWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def log(self, message: str) -> None:
        """Record a conversion warning (what was dropped and why) in /log."""
        self._log.append(message)

    def append(self, sample: Sample) -> None:
        """Append one completed sample (see `Sample.complete`)."""
        self._check_size(sample)
        samples = self.h5["samples"]
        i = self.n
        self._grow(samples, i + 1)
        for name in self._stored:
            samples[name][i] = getattr(sample, name)
        for name, value in sample.extra.items():
            self._write_extra(samples, name, np.asarray(value), i)
        self._append_grasps(sample.grasps)
        self.n += 1

    def extend(self, samples: Sequence[Sample]) -> None:
        """Append completed samples with one write per array; image chunks are compressed in threads."""
        if not samples:
            return
        for sample in samples:
            self._check_size(sample)
        group = self.h5["samples"]
        i0, i1 = self.n, self.n + len(samples)
        self._grow(group, i1)
        with ThreadPoolExecutor(os.cpu_count()) as pool:
            for name in self._stored:
                write_rows(group[name], i0, [getattr(s, name) for s in samples], pool)
            for name in samples[0].extra:
                values = [np.asarray(s.extra[name]) for s in samples]
                if name not in group:
                    self._write_extra(group, name, values[0], i0)
                    self._grow(group, i1)
                write_rows(group[name], i0, values, pool)
        self._append_grasps(Grasps.concat([s.grasps for s in samples]), [len(s.grasps) for s in samples])
        self.n = i1

    @property
    def _stored(self) -> list[str]:
        return [name for name in SAMPLE_FIELDS if name not in self.omit]

    def _check_size(self, sample: Sample) -> None:
        if "rgb" not in self.omit and sample.size != self.size:
            raise ValueError(f"sample {sample.id} is {sample.size}, the file holds {self.size}")

    def _grow(self, group: h5py.Group, n: int) -> None:
        for ds in group.values():
            if ds.shape[0] < n:
                ds.resize(max(n, 2 * ds.shape[0], 16), axis=0)

    def _write_extra(self, samples: h5py.Group, name: str, value: np.ndarray, i: int) -> None:
        if name not in samples:
            kind = "image" if value.ndim >= 2 else "small"
            dtype = STR if value.dtype.kind in "UO" else value.dtype
            self._create(samples, name, dtype, value.shape, kind)
            self._grow(samples, i + 1)
        samples[name][i] = value

    def _append_grasps(self, grasps: Grasps, counts: Sequence[int] | None = None) -> None:
        group = self.h5["grasps"]
        m0, m1 = self.m, self.m + len(grasps)
        if m1 > m0:
            values = {name: getattr(grasps, name) for name in _GRASP_FIELDS}
            values["angle_bin"] = grasps.angle_bin
            for name, value in values.items():
                group[name].resize(m1, axis=0)
                group[name][m0:m1] = value
        self.m = m1
        self._offsets.extend((m0 + np.cumsum(counts or [len(grasps)])).tolist())

    def add_split(self, name: str, parts: dict[str, np.ndarray], attrs: dict[str, Any] | None = None) -> None:
        write_split(self.h5, name, parts, attrs)

    def close(self) -> Path:
        """Trim, write /log and offsets, and rename the finished file into place."""
        samples = self.h5["samples"]
        for ds in samples.values():
            ds.resize(self.n, axis=0)
        offsets = self.h5["grasps/offsets"]
        offsets.resize(len(self._offsets), axis=0)
        offsets[:] = np.asarray(self._offsets, np.int64)
        self.h5.create_dataset("log", data=np.asarray(self._log, dtype=object), dtype=STR)
        self.h5.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the temporary file; nothing appears at the output path."""
        try:
            self.h5.close()
        finally:
            self.tmp.unlink(missing_ok=True)


def write_split(h5: h5py.File, name: str, parts: dict[str, np.ndarray], attrs: dict[str, Any] | None) -> None:
    """Store /splits/<name>/<part> index arrays, replacing a split of the same name."""
    splits = h5.require_group("splits")
    if name in splits:
        del splits[name]
    group = splits.create_group(name)
    for part, index in parts.items():
        group.create_dataset(part, data=np.asarray(index, np.int64))
    for key, value in (attrs or {}).items():
        group.attrs[key] = value


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


class GraspFile:
    """Lazy reader of a unified grasp file.

    Opens its HDF5 handle on first use in each process and pickles without it, so one instance can be
    handed to DataLoader workers.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._h5: h5py.File | None = None
        self._pid: int | None = None
        self._lazy: Any = None
        self.attrs = self._check()

    def _check(self) -> dict[str, Any]:
        h5 = self.h5
        attrs = {k: _decode(v) for k, v in h5.attrs.items()}
        if attrs.get("format") != FORMAT_NAME or "samples" not in h5:
            raise FormatError("not a unified grasp file (no format='graspdata' attribute)", self.path)
        version = attrs.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION or version < 1:
            raise FormatError(
                f"format version {version} is not supported (this graspkit reads version {FORMAT_VERSION}); "
                "upgrade graspkit",
                self.path,
            )
        attrs["sources"] = json.loads(attrs.get("sources", "[]"))
        return attrs

    @property
    def h5(self) -> h5py.File:
        if self._h5 is None or self._pid != os.getpid():
            try:
                self._h5 = h5py.File(self.path, "r")
            except FileNotFoundError:
                raise GraspDataError("no such file", self.path) from None
            except OSError:
                raise FormatError("not an HDF5 file (or it is truncated)", self.path) from None
            self._pid = os.getpid()
        return self._h5

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_h5": None, "_pid": None, "_lazy": None}

    @property
    def lazy(self) -> Any:
        """The rendering view of a `graspdata expand --lazy` file (graspdata.expand.lazy); None otherwise."""
        if self._lazy is None and "lazy" in self.attrs:
            from graspdata.expand.lazy import LazyView

            self._lazy = LazyView(self)
        return self._lazy

    def close(self) -> None:
        if self._h5 is not None and self._pid == os.getpid():
            self._h5.close()
        self._h5 = None

    def __enter__(self) -> GraspFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __len__(self) -> int:
        return int(self.h5["samples/id"].shape[0])

    @property
    def image_size(self) -> tuple[int, int]:
        h, w = self.attrs["image_size"]
        return int(h), int(w)

    @property
    def ids(self) -> list[str]:
        return [s.decode() if isinstance(s, bytes) else s for s in self.h5["samples/id"][:]]

    def index_of(self, sample_id: str) -> int:
        try:
            return self.ids.index(sample_id)
        except ValueError:
            raise GraspDataError(f"no sample with id {sample_id!r}", self.path) from None

    def read(
        self, i: int, fields: tuple[str, ...] = ("rgb", "depth_filled", "quality")
    ) -> dict[str, np.ndarray]:
        """Read some per-sample arrays of sample i."""
        samples = self.h5["samples"]
        lazy = self.lazy
        out = lazy.read(i, [name for name in fields if name in lazy.fields]) if lazy else {}
        for name in fields:
            if name in out:
                continue
            value = samples[name][i]
            out[name] = value.decode() if isinstance(value, bytes) else value
        return out

    def grasp_range(self, i: int) -> tuple[int, int]:
        offsets = self.h5["grasps/offsets"]
        lo, hi = offsets[i : i + 2]
        return int(lo), int(hi)

    def grasps(self, i: int) -> Grasps:
        lo, hi = self.grasp_range(i)
        g = self.h5["grasps"]
        return Grasps(*(g[name][lo:hi] for name in _GRASP_FIELDS))

    def sample(self, i: int) -> Sample:
        """Every stored array of sample i, extra per-sample fields included."""
        if not 0 <= i < len(self):
            raise GraspDataError(f"sample index {i} out of range (0..{len(self) - 1})", self.path)
        samples = self.h5["samples"]
        values = self.read(i, (*samples.keys(), *(self.lazy.fields if self.lazy else ())))
        core = {name: values.pop(name) for name in SAMPLE_FIELDS}
        return Sample(grasps=self.grasps(i), extra=values, **core)

    def __iter__(self) -> Iterator[Sample]:
        for i in range(len(self)):
            yield self.sample(i)

    def splits(self) -> dict[str, dict[str, np.ndarray]]:
        group = self.h5.get("splits", {})
        return {name: {part: ds[:] for part, ds in group[name].items()} for name in group}

    def log(self) -> list[str]:
        if "log" not in self.h5:
            return []
        return [s.decode() if isinstance(s, bytes) else s for s in self.h5["log"][:]]
