"""The unified HDF5 grasp format, version 1: a streaming writer and a lazy, fork-safe reader.

docs/FORMAT.md is the normative description; `graspdata.validate` checks its invariants.
"""

from __future__ import annotations

import contextlib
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
from graspdata.atomic import fsync, temporary_path
from graspdata.chunks import RowReader, encode_chunk, write_rows
from graspdata.errors import FormatError, GraspDataError
from graspdata.imagecache import ImageCache
from graspdata.lazyfile import LazyView
from graspdata.render import LABEL_FIELDS, RENDERED_FIELDS, carry_grasps, render
from graspdata.rowcache import RowCache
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
COMPRESSIONS = ("auto", "gzip", "lzf", "none")
BULK_FIELDS = ("rgb", "depth", "depth_filled")  # the arrays "auto" and "none" may leave raw
AUTO_RATIO = 0.6  # "auto" deflates a bulk array when the first sample shrinks to at most this fraction
_SMALL_CHUNK = 1024
_GRASP_CHUNK = 1024  # rows per /grasps chunk: a random read inflates this many (about 20 kB of params)
DATASET_CACHE_BYTES = (
    512 << 10
)  # HDF5's chunk cache per open dataset: table chunks fit, image chunks bypass it
_CACHE_SLOTS = 1009
ROOT_ATTRS = (  # the root attributes GraspWriter always writes, in the order validate reports them
    "format",
    "format_version",
    "created",
    "producer",
    "image_size",
    "depth_kind",
    "quality_mode",
    "angle_bins",
    "sources",
)
CORE_ATTRS = frozenset(ROOT_ATTRS)
_FLUSH_EVERY = 256  # samples whose small values and grasps are buffered before one block write


def _filters(dtype: Any, compression: str, name: str = "") -> dict[str, Any]:
    """HDF5 filter options of a dataset: (shuffle +) gzip level 1 or LZF; "none" leaves bulk images raw.

    Outside the per-field plan of a writer, "auto" means gzip.
    """
    if compression == "none":
        if name in BULK_FIELDS:
            return {}
        compression = "gzip"
    if compression == "auto":
        compression = "gzip"
    opts: dict[str, Any] = {"compression": compression}
    if compression == "gzip":
        opts["compression_opts"] = 1
    if np.dtype(dtype).itemsize > 1 and np.dtype(dtype).kind in "fiu":
        opts["shuffle"] = True
    return opts


IMAGE_FIELDS = tuple(name for name, (_, _, kind) in SAMPLE_FIELDS.items() if kind == "image")
Plan = dict[str, str]  # image field -> "gzip" | "lzf" | "none"


def compression_plan(compression: str, sample: Sample | None = None) -> Plan:
    """The filter of each image field. "auto" tries gzip on this sample's rgb and depth: an array that does not
    shrink to AUTO_RATIO (a noisy photograph, sensor depth) is stored raw, for speed; the rest is gzip."""
    if compression != "auto":
        return dict.fromkeys(IMAGE_FIELDS, compression)
    if sample is None:
        raise ValueError('compression "auto" needs a sample to decide on')
    plan = dict.fromkeys(IMAGE_FIELDS, "gzip")
    for name in ("rgb", "depth"):
        value = getattr(sample, name)
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "uif":
            continue  # not stored here (a lazy file renders it)
        encoded = encode_chunk(value, value.dtype, value.dtype.itemsize > 1, 1)
        plan[name] = "gzip" if len(encoded) <= AUTO_RATIO * value.nbytes else "none"
    plan["depth_filled"] = plan["depth"]
    return plan


def encode_images(sample: Sample, plan: Plan) -> dict[str, bytes]:
    """The deflated image chunks of a completed sample, encoded exactly as GraspWriter stores them.

    Lets conversion workers do the compression in parallel; the writer then only copies bytes. A
    depth_filled equal to depth (no holes) reuses depth's chunk. LZF and raw arrays are left to HDF5.
    """
    out: dict[str, bytes] = {}
    for name in IMAGE_FIELDS:
        dtype = np.dtype(SAMPLE_FIELDS[name][0])
        opts = _filters(dtype, plan[name], name)
        if opts.get("compression") != "gzip":
            continue
        value = getattr(sample, name)
        if name == "depth_filled" and "depth" in out and np.array_equal(value, sample.depth):
            out[name] = out["depth"]
            continue
        out[name] = encode_chunk(value, dtype, opts.get("shuffle", False), opts["compression_opts"])
    return out


class GraspWriter:
    """Streams samples into a new file at a temporary name; renamed into place only by a clean `close()`.

    Use as a context manager: an exception (or Ctrl-C) inside the block removes the temporary file and
    leaves nothing at `path`. Fields named in `omit` are not stored under /samples (a lazy file, whose
    reader renders them; see graspdata.lazyfile).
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
        compression: str = "auto",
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
        self._ds: dict[str, h5py.Dataset] = {}
        self._kind: dict[str, str] = {}
        self._pending: dict[str, list] = {}
        self._zero: dict[str, tuple[int, ...]] = {}
        self._field_attrs = {"instance_mask": {"method": instance_mask_method}, "depth": {"units": "m"}}
        self.plan = None if self.compression == "auto" else compression_plan(self.compression)
        for name, (dtype, shape_fn, kind) in SAMPLE_FIELDS.items():
            if name not in self.omit and (kind != "image" or self.plan is not None):
                self._create(samples, name, dtype, shape_fn(h, w), kind)
        grasps = self.h5.create_group("grasps")
        grasps.create_dataset("offsets", data=np.zeros(1, np.int64), maxshape=(None,), chunks=(_GRASP_CHUNK,))
        for name, (dtype, shape) in GRASP_FIELDS.items():
            grasps.create_dataset(
                name,
                shape=(0, *shape),
                maxshape=(None, *shape),
                dtype=dtype,
                chunks=(_GRASP_CHUNK, *shape),
                **_filters(dtype, self.compression, "grasps"),
            )
        self.h5.create_group("splits")
        self._offsets = [0]
        self._pending_grasps: list[Grasps] = []
        self._flushed = 0
        self._capacity = 0

    def _create(self, group: h5py.Group, name: str, dtype: Any, shape: tuple, kind: str) -> None:
        chunk = (1, *shape) if kind == "image" else (_SMALL_CHUNK, *shape)
        compression = self.plan[name] if self.plan and name in self.plan else self.compression
        opts = {} if dtype is STR else _filters(dtype, compression, name)
        self._ds[name] = ds = group.create_dataset(
            name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=chunk, **opts
        )
        ds.attrs.update(self._field_attrs.get(name, {}))
        self._kind[name] = kind
        self._zero[name] = (0,) * len(shape)
        self._pending[name] = []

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
        self._decide(sample)
        self._reserve(self.n + 1)
        chunks = sample.chunks or encode_images(sample, self.plan)
        for name in self._image_names(sample):
            ds = self._ds[name]
            value = chunks.get(name) if self.plan.get(name) == "gzip" else None
            if value is not None:
                ds.id.write_direct_chunk((self.n, *self._zero[name]), value)
            else:
                write_rows(ds, self.n, [self._value(sample, name)])
        self._buffer(sample)
        self.n += 1

    def extend(self, samples: Sequence[Sample]) -> None:
        """Append completed samples with one write per array; image chunks are compressed in threads."""
        if not samples:
            return
        for sample in samples:
            self._check_size(sample)
        self._decide(samples[0])
        self._reserve(self.n + len(samples))
        with ThreadPoolExecutor(os.cpu_count()) as pool:
            for name in self._image_names(samples[0]):
                write_rows(self._ds[name], self.n, [self._value(s, name) for s in samples], pool)
        for sample in samples:
            self._buffer(sample)
            self.n += 1

    def _decide(self, sample: Sample) -> None:
        """Under "auto", fix the compression plan on the first sample and create the image datasets."""
        if self.plan is not None:
            return
        self.plan = compression_plan("auto", sample)
        h, w = self.size
        for name in IMAGE_FIELDS:
            if name not in self.omit:
                dtype, shape_fn, kind = SAMPLE_FIELDS[name]
                self._create(self.h5["samples"], name, dtype, shape_fn(h, w), kind)

    @staticmethod
    def _value(sample: Sample, name: str) -> Any:
        return sample.extra[name] if name in sample.extra else getattr(sample, name)

    def _image_names(self, sample: Sample) -> list[str]:
        """The image datasets a sample fills (creating those of new extra fields on first sight)."""
        for name, value in sample.extra.items():
            if name not in self._ds:
                self._create_extra(name, np.asarray(value))
        return [name for name in self._ds if self._kind[name] == "image"]

    def _create_extra(self, name: str, value: np.ndarray) -> None:
        if self.n:
            raise ValueError(f"extra field {name!r} first appears at sample {self.n}; every sample needs it")
        kind = "image" if value.ndim >= 2 else "small"
        dtype = STR if value.dtype.kind in "UO" else value.dtype
        self._create(self.h5["samples"], name, dtype, value.shape, kind)
        self._reserve(self.n + 1, force=True)

    def _buffer(self, sample: Sample) -> None:
        """Queue the small per-sample values and the grasps; written in blocks by `_flush`."""
        for name in self._ds:
            if self._kind[name] == "small":
                self._pending[name].append(self._value(sample, name))
        grasps = sample.grasps
        self._pending_grasps.append(grasps)
        self.m += len(grasps)
        self._offsets.append(self.m)
        if len(self._pending_grasps) >= _FLUSH_EVERY:
            self._flush()

    def _flush(self) -> None:
        count = len(self._pending_grasps)
        if not count:
            return
        start = self._flushed
        for name, values in self._pending.items():
            if values:
                write_rows(self._ds[name], start, values)
                values.clear()
        grasps = Grasps.concat(self._pending_grasps)
        self._pending_grasps.clear()
        self._flushed += count
        if len(grasps):
            group = self.h5["grasps"]
            m0 = group["params"].shape[0]
            columns = {name: getattr(grasps, name) for name in _GRASP_FIELDS}
            columns["angle_bin"] = grasps.angle_bin
            for name, value in columns.items():
                group[name].resize(m0 + len(grasps), axis=0)
                group[name][m0:] = value

    def _reserve(self, n: int, force: bool = False) -> None:
        """Grow every /samples dataset to hold at least n rows (doubling, trimmed by close)."""
        if n <= self._capacity and not force:
            return
        self._capacity = max(n, 2 * self._capacity, 16)
        for ds in self._ds.values():
            if ds.shape[0] < self._capacity:
                ds.resize(self._capacity, axis=0)

    def _check_size(self, sample: Sample) -> None:
        if "rgb" not in self.omit and sample.size != self.size:
            raise ValueError(f"sample {sample.id} is {sample.size}, the file holds {self.size}")

    def add_split(self, name: str, parts: dict[str, np.ndarray], attrs: dict[str, Any] | None = None) -> None:
        write_split(self.h5, name, parts, attrs)

    def close(self) -> Path:
        """Trim, write /log and offsets, flush to disk and rename the finished file into place.

        Any failure (a full disk) removes the temporary file and raises; nothing appears at the output path.
        """
        try:
            self._finish()
            fsync(self.tmp)
            os.replace(self.tmp, self.path)
            fsync(self.path.parent)
        except OSError as exc:
            self.abort()
            raise GraspDataError(f"cannot write output ({exc.strerror or exc})", self.path) from None
        except BaseException:
            self.abort()
            raise
        return self.path

    def _finish(self) -> None:
        self._flush()
        for ds in self._ds.values():
            ds.resize(self.n, axis=0)
        offsets = self.h5["grasps/offsets"]
        offsets.resize(len(self._offsets), axis=0)
        offsets[:] = np.asarray(self._offsets, np.int64)
        self.h5.create_dataset("log", data=np.asarray(self._log, dtype=object), dtype=STR)
        self.h5.close()

    def abort(self) -> None:
        """Drop the temporary file; nothing appears at the output path."""
        try:
            with contextlib.suppress(Exception):  # a file that is being deleted need not close cleanly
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


def _open(path: Path) -> h5py.File:
    """The file opened read-only, with HDF5's chunk cache bounded per dataset (DATASET_CACHE_BYTES)."""
    try:
        return h5py.File(path, "r", rdcc_nbytes=DATASET_CACHE_BYTES, rdcc_nslots=_CACHE_SLOTS)
    except FileNotFoundError:
        raise GraspDataError("no such file", path) from None
    except OSError:
        raise FormatError("not an HDF5 file (or it is truncated)", path) from None


def _header(h5: h5py.File, path: Path) -> tuple[dict[str, Any], int]:
    """The root attributes (sources parsed from JSON where it parses) and the number of samples."""
    attrs = {k: _decode(v) for k, v in h5.attrs.items()}
    if attrs.get("format") != FORMAT_NAME or "samples" not in h5:
        raise FormatError("not a unified grasp file (no format='graspdata' attribute)", path)
    version = attrs.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION or version < 1:
        raise FormatError(
            f"format version {version} is not supported (this graspkit reads version {FORMAT_VERSION}); "
            "upgrade graspkit",
            path,
        )
    with contextlib.suppress(TypeError, ValueError):  # left as it is for validate to report
        attrs["sources"] = json.loads(attrs.get("sources", "[]"))
    samples = h5["samples"]
    return attrs, int(samples["id"].shape[0]) if "id" in samples else 0


class _Local:
    """What one process holds of a file: its HDF5 handle, open datasets, row readers, caches and ids."""

    def __init__(self, path: Path):
        self.pid = os.getpid()
        self.h5 = _open(path)
        self.datasets: dict[str, h5py.Dataset] = {}
        self.readers: dict[str, RowReader] = {}
        self.rows = RowCache(self.h5)
        self.images = ImageCache(self.h5)
        self.lazy: LazyView | None = None
        self.ids: list[str] | None = None
        self.index: dict[str, int] | None = None


class GraspFile:
    """Reader of a unified grasp file, safe to hand to DataLoader workers (fork or spawn).

    The constructor checks the header and closes the file again; each process opens its own handle on first
    use (a handle inherited through fork is dropped unused) and keeps its datasets open, so small reads
    (`grasps`, per-sample values) cost microseconds. Pickles without any handle. Not shared between threads.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._local: _Local | None = None
        with _open(self.path) as h5:
            self.attrs, self._n = _header(h5, self.path)

    @property
    def _here(self) -> _Local:
        local = self._local
        if local is None or local.pid != os.getpid():
            local = self._local = _Local(self.path)
        return local

    @property
    def h5(self) -> h5py.File:
        """This process's read-only HDF5 handle."""
        return self._here.h5

    def dataset(self, name: str) -> h5py.Dataset:
        """The dataset at path `name`, kept open for this process (HDF5 caches its recent chunks)."""
        local = self._here
        ds = local.datasets.get(name)
        if ds is None:
            ds = local.datasets[name] = local.h5[name]
        return ds

    def rows(self, name: str, lo: int, hi: int) -> np.ndarray:
        """A copy of rows lo:hi of the small table at path `name` (through this process's row cache)."""
        return self._here.rows.rows(name, lo, hi)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_local": None}

    @property
    def lazy(self) -> LazyView | None:
        """The rendering view of a `graspdata expand --lazy` file (graspdata.lazyfile); None otherwise."""
        if "lazy" not in self.attrs:
            return None
        local = self._here
        if local.lazy is None:
            local.lazy = LazyView(self)
        return local.lazy

    def close(self) -> None:
        if self._local is not None and self._local.pid == os.getpid():
            self._local.h5.close()
        self._local = None

    def __enter__(self) -> GraspFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __len__(self) -> int:
        return self._n

    @property
    def image_size(self) -> tuple[int, int]:
        h, w = self.attrs["image_size"]
        return int(h), int(w)

    @property
    def ids(self) -> list[str]:
        """Every sample id (read once per process; each call returns a fresh list)."""
        local = self._here
        if local.ids is None:
            local.ids = self.dataset("samples/id").asstr()[:].tolist()
        return list(local.ids)

    def index_of(self, sample_id: str) -> int:
        local = self._here
        if local.index is None:
            local.index = {sid: i for i, sid in enumerate(self.ids)}
        try:
            return local.index[sample_id]
        except KeyError:
            raise GraspDataError(f"no sample with id {sample_id!r}", self.path) from None

    def read(
        self, i: int, fields: tuple[str, ...] = ("rgb", "depth_filled", "quality")
    ) -> dict[str, np.ndarray]:
        """Some per-sample arrays of sample i, each an owned, writable array (strings as str)."""
        self._check_index(i)
        lazy = self.lazy
        out = lazy.read(i, [name for name in fields if name in lazy.fields]) if lazy else {}
        for name in fields:
            if name in out:
                continue
            value = self._reader(name)(i)
            out[name] = value.decode() if isinstance(value, bytes) else value
        return out

    def _reader(self, name: str) -> RowReader:
        """A cached row reader of /samples/<name> for the handle of this process."""
        local = self._here
        reader = local.readers.get(name)
        if reader is None:
            reader = local.readers[name] = RowReader(self.dataset(f"samples/{name}"))
        return reader

    def read_warped(
        self,
        i: int,
        fields: Sequence[str],
        matrix: np.ndarray,
        size: tuple[int, int],
        *,
        select: Sequence[int] | None = None,
        quality_mode: str | None = None,
    ) -> dict[str, np.ndarray]:
        """Fields of sample i resampled into an output of `size` (H, W) through `matrix` (sample -> output).

        `fields` are of RENDERED_FIELDS: image fields are warped as `graspdata expand` warps them; label
        maps are drawn from `warped_grasps(i, matrix, size, select)`. For the same map the arrays are
        bit-identical to what `graspdata expand` writes (scene-5deg without a crop: select None; a
        ynet-1deg crop of grasp j: select [j]). The last decoded images stay cached per process
        (IMAGE_CACHE_BYTES), so many crops of one image decode it once.
        """
        if self.lazy is not None:
            raise GraspDataError(
                "read_warped needs stored images; a lazy file renders them (use read)", self.path
            )
        unknown = [name for name in fields if name not in RENDERED_FIELDS]
        if unknown:
            raise ValueError(f"cannot warp {unknown} (choose from {', '.join(RENDERED_FIELDS)})")
        self._check_index(i)
        matrix = np.asarray(matrix, np.float64).reshape(2, 3)
        size = (int(size[0]), int(size[1]))
        grasps = (
            self.warped_grasps(i, matrix, size, select) if any(n in LABEL_FIELDS for n in fields) else None
        )
        images = self._here.images
        return render(
            lambda name, rows, cols: images.window(f"samples/{name}", i, rows, cols),
            fields,
            matrix,
            size,
            self.image_size,
            None if grasps is None else (grasps.params, grasps.positive),
            quality_mode or self.attrs["quality_mode"],
        )

    def warped_grasps(
        self, i: int, matrix: np.ndarray, size: tuple[int, int], select: Sequence[int] | None = None
    ) -> Grasps:
        """The grasps of sample i moved through `matrix` into an output of `size`, as `graspdata expand` carries
        them: all that stay inside the frame (select None), else the selected ones wherever they land."""
        grasps = self.grasps(i)
        if select is not None:
            grasps = grasps.select(np.asarray(select, np.int64))
        return carry_grasps(grasps, np.asarray(matrix, np.float64), size, keep_outside=select is not None)[0]

    def grasp_range(self, i: int) -> tuple[int, int]:
        """Rows offsets[i]:offsets[i+1] of /grasps hold the grasps of sample i."""
        lo, hi = self.rows("grasps/offsets", i, i + 2)
        return int(lo), int(hi)

    def grasps(self, i: int) -> Grasps:
        lo, hi = self.grasp_range(i)
        return Grasps(*(self.rows(f"grasps/{name}", lo, hi) for name in _GRASP_FIELDS))

    def sample(self, i: int) -> Sample:
        """Every stored array of sample i, extra per-sample fields included."""
        self._check_index(i)
        lazy = self.lazy
        values = self.read(i, (*self.h5["samples"].keys(), *(lazy.fields if lazy else ())))
        core = {name: values.pop(name) for name in SAMPLE_FIELDS}
        return Sample(grasps=self.grasps(i), extra=values, **core)

    def _check_index(self, i: int) -> None:
        if not 0 <= i < len(self):
            raise GraspDataError(f"sample index {i} out of range (0..{len(self) - 1})", self.path)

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


def mask_method(f: GraspFile) -> str:
    """How the instance masks were made (the attribute travels with the masks: /lazy in a lazy file)."""
    group = "lazy" if "lazy" in f.attrs else "samples"
    value = f.h5[group]["instance_mask"].attrs.get("method", "none")
    return value.decode() if isinstance(value, bytes) else str(value)
