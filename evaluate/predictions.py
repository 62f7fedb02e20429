"""Predictions files: a model's ranked grasps per sample, written by any program and scored by `grasp-eval score`.

The layout (docs/FORMAT.md, "Predictions files") is the spec: a streaming writer and a checking reader. The rank is
the row order, the producer's own: row 0 of a sample is the grasp the method would execute (the cascade's is the
best grasp whose fingers are clear, not always its highest score), so nothing here re-sorts by score.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from graspdata import __version__
from graspdata.atomic import temporary_path
from graspdata.errors import FormatError, GraspDataError
from graspdata.geometry import normalize_angle

FORMAT_NAME = "grasp-predictions"
FORMAT_VERSION = 1
GROUP = "predictions"
NAMING_ATTRS = ("model", "data", "split", "options")  # what every producer writes next to the format attrs
STR = h5py.string_dtype("utf-8")
_FLUSH_EVERY = 4096  # samples buffered before one block write
_CHUNK = 4096


def _attr_value(value: Any) -> Any:
    """Root attributes are strings or numbers; mappings and lists are stored as JSON text, paths as text."""
    if isinstance(value, (Mapping, list, tuple)):
        return json.dumps(value, sort_keys=True, default=str)
    return str(value) if isinstance(value, Path) else value


def _clean(sample_id: str, params: Any, scores: Any) -> tuple[np.ndarray, np.ndarray]:
    """Check one sample's grasps and return them in the given (rank) order as float32, theta reduced to [0, pi)."""
    params = np.asarray(params, dtype=np.float64)
    scores = np.asarray(scores, dtype=np.float64)
    if params.size == 0 and scores.size == 0:
        return np.zeros((0, 5), np.float32), np.zeros(0, np.float32)
    if params.ndim != 2 or params.shape[1] != 5 or scores.shape != (len(params),):
        raise ValueError(
            f"sample {sample_id!r}: params {params.shape} and scores {scores.shape}; expected (K, 5), (K,)"
        )
    if not (np.isfinite(params).all() and np.isfinite(scores).all()):
        raise ValueError(f"sample {sample_id!r}: non-finite params or scores")
    if (params[:, 3:] < 0).any():
        raise ValueError(f"sample {sample_id!r}: negative opening or jaw")
    params = params.astype(np.float32)
    params[:, 2] = normalize_angle(params[:, 2].astype(np.float64))
    params[params[:, 2] >= np.float32(np.pi), 2] = 0.0  # a theta just below pi rounds up to float32(pi)
    return params, scores.astype(np.float32)


class PredictionWriter:
    """Streams ranked grasps per sample into a new predictions file; renamed into place by a clean `close()`.

    `attrs` name the model, the data file, the split ("NAME/PART" or "") and the options (a mapping, stored as
    JSON); more attributes are welcome. Use as a context manager: an exception inside the block leaves nothing
    at `path`. A caller's mistake (bad shapes, NaN, a repeated id) raises ValueError.
    """

    def __init__(self, path: str | Path, attrs: Mapping[str, Any]):
        self.path = Path(path)
        self.tmp = temporary_path(self.path)
        self._seen: set[str] = set()
        self._ids: list[str] = []
        self._params: list[np.ndarray] = []
        self._scores: list[np.ndarray] = []
        self._offsets = [0]
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.h5 = h5py.File(self.tmp, "w")
        except OSError as exc:
            raise GraspDataError(f"cannot write output ({exc.strerror or exc})", self.path) from None
        try:
            self._create(attrs)
        except BaseException:
            self.abort()
            raise

    def _create(self, attrs: Mapping[str, Any]) -> None:
        root = self.h5.attrs
        root["format"] = FORMAT_NAME
        root["format_version"] = FORMAT_VERSION
        root["producer"] = f"graspkit {__version__}"
        defaults = {"model": "", "data": "", "split": "", "options": {}}
        for key, value in {**defaults, **attrs}.items():
            root[key] = _attr_value(value)
        group = self.h5.create_group(GROUP)
        group.create_dataset("sample_id", shape=(0,), maxshape=(None,), dtype=STR, chunks=(_CHUNK,))
        opts = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
        group.create_dataset("params", (0, 5), np.float32, maxshape=(None, 5), chunks=(_CHUNK, 5), **opts)
        group.create_dataset("score", (0,), np.float32, maxshape=(None,), chunks=(_CHUNK,), **opts)

    def __enter__(self) -> PredictionWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __len__(self) -> int:
        return len(self._offsets) - 1

    def add(self, sample_id: str, params: Any, scores: Any) -> None:
        """Add one sample's grasps (K, 5) with their scores (K,), ranked: the first is the method's top-1."""
        if not isinstance(sample_id, str) or not sample_id:
            raise ValueError(f"sample id must be a non-empty string, not {sample_id!r}")
        if sample_id in self._seen:
            raise ValueError(f"sample {sample_id!r} was already added")
        ranked, ranked_scores = _clean(sample_id, params, scores)
        self._seen.add(sample_id)
        self._ids.append(sample_id)
        self._params.append(ranked)
        self._scores.append(ranked_scores)
        self._offsets.append(self._offsets[-1] + len(ranked))
        if len(self._ids) >= _FLUSH_EVERY:
            self._flush()

    def _flush(self) -> None:
        group = self.h5[GROUP]
        for name, parts in (("sample_id", self._ids), ("params", self._params), ("score", self._scores)):
            if not parts:
                continue
            block = np.asarray(parts, dtype=object) if name == "sample_id" else np.concatenate(parts)
            ds = group[name]
            start = ds.shape[0]
            ds.resize(start + len(block), axis=0)
            ds[start:] = block
            parts.clear()

    def close(self) -> Path:
        """Write the offsets and the creation time, and rename the finished file into place."""
        self._flush()
        self.h5[GROUP].create_dataset("offsets", data=np.asarray(self._offsets, np.int64))
        self.h5.attrs["created"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        self.h5.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the temporary file; nothing appears at the output path."""
        try:
            self.h5.close()
        finally:
            self.tmp.unlink(missing_ok=True)


@dataclass
class Predictions:
    """A predictions file held in memory: CSR rows of ranked grasps per sample id."""

    path: Path
    attrs: dict[str, Any]
    sample_id: list[str]
    offsets: np.ndarray  # (N+1,) int64
    params: np.ndarray  # (M, 5) float32, ranked within each sample (row order = rank, 0 = top-1)
    score: np.ndarray  # (M,) float32, the model's confidence (in any order within a sample)

    def __len__(self) -> int:
        return len(self.sample_id)

    @property
    def counts(self) -> np.ndarray:
        """How many grasps each sample has."""
        return np.diff(self.offsets)

    @property
    def row_sample(self) -> np.ndarray:
        """(M,) the index (into sample_id) of the sample each row belongs to."""
        return np.repeat(np.arange(len(self)), self.counts)

    @property
    def rank(self) -> np.ndarray:
        """(M,) the 0-based rank of each row within its sample (0 = the method's top-1)."""
        return np.arange(len(self.score)) - np.repeat(self.offsets[:-1], self.counts)

    def grasps(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The ranked params and scores of sample i."""
        lo, hi = self.offsets[i], self.offsets[i + 1]
        return self.params[lo:hi], self.score[lo:hi]


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def read_predictions(path: str | Path) -> Predictions:
    """Read and check a predictions file; any violation of the layout is a one-line FormatError."""
    path = Path(path)
    try:
        h5 = h5py.File(path, "r")
    except FileNotFoundError:
        raise GraspDataError("no such file", path) from None
    except OSError:
        raise FormatError("not an HDF5 file (or it is truncated)", path) from None
    with h5:
        attrs = _check_attrs(h5, path)
        arrays = {name: _dataset(h5, name, path) for name in ("sample_id", "offsets", "params", "score")}
    ids = [_decode(s) for s in arrays["sample_id"]]
    pred = Predictions(path, attrs, ids, arrays["offsets"], arrays["params"], arrays["score"])
    _check_layout(pred)
    _check_values(pred)
    return pred


def _check_attrs(h5: h5py.File, path: Path) -> dict[str, Any]:
    attrs = {key: _decode(value) for key, value in h5.attrs.items()}
    if attrs.get("format") != FORMAT_NAME or GROUP not in h5:
        hint = (
            " (it is a unified grasp data file: pass it as --data)"
            if attrs.get("format") == "graspdata"
            else ""
        )
        raise FormatError(f"not a predictions file (no format='{FORMAT_NAME}' attribute){hint}", path)
    version = attrs.get("format_version")
    if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise FormatError(
            f"predictions format version {version} is not supported (this graspkit reads version "
            f"{FORMAT_VERSION}); upgrade graspkit",
            path,
        )
    if isinstance(attrs.get("options"), str):
        with contextlib.suppress(json.JSONDecodeError):  # a free-text options attribute stays as written
            attrs["options"] = json.loads(attrs["options"])
    return attrs


_KINDS = {"sample_id": "OSU", "offsets": "iu", "params": "f", "score": "f"}


def _dataset(h5: h5py.File, name: str, path: Path) -> np.ndarray:
    ds = h5[GROUP].get(name)
    if not isinstance(ds, h5py.Dataset):
        raise FormatError(f"missing /{GROUP}/{name}", path)
    kind = "O" if h5py.check_string_dtype(ds.dtype) else ds.dtype.kind
    if kind not in _KINDS[name]:
        raise FormatError(
            f"/{GROUP}/{name} has dtype {ds.dtype}, not {'str' if name == 'sample_id' else _KINDS[name]}",
            path,
        )
    value = ds[()]
    if name == "offsets":
        return value.astype(np.int64)
    return value if name == "sample_id" else value.astype(np.float32)


def _check_layout(pred: Predictions) -> None:
    """Shapes and offsets: (N,) ids, (N+1,) offsets from 0 to M never decreasing, (M, 5) params, (M,) scores."""
    n, m = len(pred.sample_id), len(pred.score)
    shapes = {
        "sample_id": (np.shape(pred.sample_id), (n,)),
        "offsets": (pred.offsets.shape, (n + 1,)),
        "params": (pred.params.shape, (m, 5)),
        "score": (pred.score.shape, (m,)),
    }
    for name, (shape, expected) in shapes.items():
        if shape != expected:
            raise FormatError(
                f"/{GROUP}/{name} has shape {shape}; expected {expected} (N={n}, M={m})", pred.path
            )
    off = pred.offsets
    if off[0] != 0 or off[-1] != m or (np.diff(off) < 0).any():
        raise FormatError(f"/{GROUP}/offsets must start at 0, never decrease and end at M={m}", pred.path)
    seen: set[str] = set()
    for sample_id in pred.sample_id:
        if not isinstance(sample_id, str) or not sample_id:
            raise FormatError(f"/{GROUP}/sample_id holds an empty id", pred.path)
        if sample_id in seen:
            raise FormatError(f"/{GROUP}/sample_id holds {sample_id!r} twice", pred.path)
        seen.add(sample_id)


def _check_values(pred: Predictions) -> None:
    """Finite params in range and finite scores."""
    rows = pred.row_sample
    problems = [
        ("params", ~np.isfinite(pred.params).all(axis=1), "non-finite params"),
        ("score", ~np.isfinite(pred.score), "a non-finite score"),
        ("params", (pred.params[:, 2] < 0) | (pred.params[:, 2] >= np.pi), "theta outside [0, pi)"),
        ("params", (pred.params[:, 3:] < 0).any(axis=1), "a negative opening or jaw"),
    ]
    for name, bad, what in problems:
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            sample_id = pred.sample_id[rows[row]]
            raise FormatError(f"/{GROUP}/{name} row {row} (sample {sample_id!r}): {what}", pred.path)
