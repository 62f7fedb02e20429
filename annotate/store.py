"""The unified file behind the annotator: originals into the edit model, atomic saves out of it.

A save writes a complete new file next to the old one (untouched datasets are copied chunk by chunk, without
recompressing), regenerates the derived data of every edited sample (params, corners, angle bins and the
quality/angle/width maps), and renames it over the old file: a crash or kill during a save leaves the previous
file as it was. Review marks and the edit log live under /annotations (docs/annotate.md).
"""

from __future__ import annotations

import os
import stat
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from annotate.model import Grasp, LogEntry, SampleState, Snapshot, Summary, params_of
from graspdata.atomic import fsync
from graspdata.digest import sample_digest
from graspdata.errors import FormatError, GraspDataError
from graspdata.format import GRASP_FIELDS, STR, GraspFile, temporary_path
from graspdata.geometry import params_to_corners
from graspdata.labels import label_maps
from graspdata.sample import Grasps

ANNOTATIONS = "annotations"
LOG_FIELDS = ("time", "client", "sample", "sample_id", "action")
LABEL_MAPS = ("quality", "angle", "width")


@dataclass(frozen=True)
class SaveReport:
    seconds: float
    samples: int  # edited samples written
    entries: int  # new log entries written


def _strings(ds: h5py.Dataset) -> list[str]:
    return [s.decode() if isinstance(s, bytes) else str(s) for s in ds[:]]


class Store:
    """One unified file opened for annotation. Reads are thread-safe; `save` replaces the file atomically."""

    def __init__(self, path: str | Path, readonly: bool = False):
        self.path = Path(path)
        if self.path.is_dir():
            raise GraspDataError("is a directory; give a unified grasp file (.h5)", self.path)
        self._lock = threading.RLock()
        self.file = GraspFile(self.path)
        self._check_layout()
        reason = "opened with --readonly" if readonly else self._readonly_reason()
        self.readonly = reason is not None
        self.notice = f"read-only: {reason}; edits cannot be saved" if reason else None
        self._read_tables()

    # ------------------------------------------------------------------------------------------ opening

    def _check_layout(self) -> None:
        h5 = self.file.h5
        for name in ("grasps/offsets", *(f"grasps/{k}" for k in GRASP_FIELDS)):
            if name not in h5:
                raise FormatError(f"not a unified grasp file (no /{name})", self.path)
        n = len(self.file)
        if h5["grasps/offsets"].shape != (n + 1,):
            raise FormatError(f"/grasps/offsets must hold {n + 1} entries", self.path)
        if ANNOTATIONS in h5:
            for name in ("reviewed", "flagged", "note"):
                if name in h5[ANNOTATIONS] and h5[ANNOTATIONS][name].shape != (n,):
                    raise FormatError(f"/{ANNOTATIONS}/{name} must hold {n} entries", self.path)

    def _readonly_reason(self) -> str | None:
        if "lazy" in self.file.attrs:
            return (
                "a lazy expansion (graspdata expand --lazy) renders its images and labels from its base, so "
                "edits could not be saved into it; annotate the base file, or a plain copy (graspdata merge "
                f"{self.path.name} -o PLAIN.h5)"
            )
        mode = stat.S_IMODE(self.path.stat().st_mode)
        if not os.access(self.path, os.W_OK) or not mode & 0o222:
            return "the file is not writable"
        if not os.access(self.path.parent, os.W_OK):
            return f"its folder {self.path.parent} is not writable (a save writes a new file next to it)"
        extra = sorted(set(self.file.h5["grasps"]) - {"offsets", *GRASP_FIELDS})
        if extra:
            return f"it has per-grasp arrays this annotator cannot keep in step ({', '.join(extra)})"
        return None

    def _read_tables(self) -> None:
        h5 = self.file.h5
        self.ids = self.file.ids
        self.size = self.file.image_size
        self.quality_mode = str(self.file.attrs.get("quality_mode", "full"))
        self._offsets = h5["grasps/offsets"][:].astype(np.int64)
        self._positive = h5["grasps/positive"][:].astype(bool)
        n = len(self.ids)
        ann = h5.get(ANNOTATIONS, {})
        self._reviewed = ann["reviewed"][:].astype(bool) if "reviewed" in ann else np.zeros(n, bool)
        self._flagged = ann["flagged"][:].astype(bool) if "flagged" in ann else np.zeros(n, bool)
        self._notes = _strings(ann["note"]) if "note" in ann else [""] * n
        self._saved_actions: dict[int, list[str]] | None = None

    def __len__(self) -> int:
        return len(self.ids)

    def close(self) -> None:
        with self._lock:
            self.file.close()

    # ---------------------------------------------------------------------------------------- reading

    def load(self, i: int) -> SampleState:
        """Sample i as stored: its rectangles (source corners kept) and review marks."""
        with self._lock:
            g = self.file.grasps(i)
        rows = zip(
            g.params.tolist(), g.corners.reshape(-1, 8).tolist(), g.positive, g.instance, g.score, strict=True
        )
        grasps = tuple(
            Grasp(*p, positive=bool(pos), instance=int(inst), score=float(score), corners=tuple(c))
            for p, c, pos, inst, score in rows
        )
        return SampleState(grasps, bool(self._reviewed[i]), bool(self._flagged[i]), self._notes[i])

    def summary(self) -> Summary:
        counts = np.diff(self._offsets)
        owner = np.repeat(np.arange(len(counts)), counts)
        negatives = np.bincount(owner, weights=~self._positive, minlength=len(counts)).astype(np.int64)
        return Summary(counts.copy(), negatives, self._reviewed.copy(), self._flagged.copy())

    def image(self, i: int, name: str) -> np.ndarray:
        """One per-sample array (rgb, depth, depth_filled, quality, ...) of sample i."""
        with self._lock:
            return self.file.read(i, (name,))[name]

    def instance_at(self, i: int, u: float, v: float) -> int:
        """The object under pixel (u, v) of sample i in /samples/instance_mask; -1 for none or no masks."""
        h, w = self.size
        row, col = round(v), round(u)
        if not (0 <= row < h and 0 <= col < w):
            return -1
        with self._lock:  # the saver reopens the file: every read of it under the lock
            if "instance_mask" not in self.file.h5["samples"]:
                return -1
            value = int(self.file.h5["samples/instance_mask"][i, row, col])
        return value if value > 0 else -1

    def digest(self, i: int) -> str:
        """Sample i's content digest (graspdata.digest): what cached proposals must have been made on."""
        with self._lock:
            return sample_digest(self.file.h5, i)

    def log(self) -> list[LogEntry]:
        """The edit log stored in the file."""
        with self._lock:
            group = self.file.h5.get(f"{ANNOTATIONS}/log")
            if group is None:
                return []
            text = {k: _strings(group[k]) for k in LOG_FIELDS if k != "sample"}
            samples = group["sample"][:].tolist()
        return [
            LogEntry(t, c, s, sid, a)
            for t, c, s, sid, a in zip(
                text["time"], text["client"], samples, text["sample_id"], text["action"], strict=True
            )
        ]

    def actions(self, i: int) -> list[str]:
        """The logged actions of sample i as saved (read once per save)."""
        with self._lock:
            if self._saved_actions is None:
                by_sample: dict[int, list[str]] = {}
                for e in self.log():
                    by_sample.setdefault(e.sample, []).append(e.action)
                self._saved_actions = by_sample
            return self._saved_actions.get(i, [])

    # ----------------------------------------------------------------------------------------- saving

    def save(self, snapshot: Snapshot) -> SaveReport:
        """Write the snapshot's edits into a new complete file and rename it over the old one."""
        if self.readonly:
            raise GraspDataError(self.notice or "read-only", self.path)
        start = time.perf_counter()
        tmp = temporary_path(self.path)
        try:
            with h5py.File(tmp, "w") as out:
                self._write(out, snapshot)
            fsync(tmp)
            os.chmod(tmp, stat.S_IMODE(self.path.stat().st_mode))
            with self._lock:
                self.file.close()
                try:
                    os.replace(tmp, self.path)
                    fsync(self.path.parent)
                finally:
                    self.file = GraspFile(self.path)
                    self._read_tables()
        except OSError as exc:
            raise GraspDataError(
                f"cannot save ({exc.strerror or exc}); the file on disk is unchanged", self.path
            ) from None
        finally:
            tmp.unlink(missing_ok=True)
        return SaveReport(time.perf_counter() - start, len(snapshot.states), len(snapshot.log))

    def _write(self, out: h5py.File, snapshot: Snapshot) -> None:
        src = self.file.h5
        out.attrs.update(dict(src.attrs))
        for name in src:
            if name not in ("grasps", ANNOTATIONS):
                src.copy(src[name], out, name)  # H5Ocopy: raw chunks, no recompression
        grasps = {i: _to_grasps(state) for i, state in snapshot.states.items()}
        self._write_labels(out["samples"], grasps)
        self._write_grasps(src["grasps"], out.create_group("grasps"), grasps)
        self._write_annotations(out.create_group(ANNOTATIONS), snapshot)

    def _write_labels(self, samples: h5py.Group, grasps: dict[int, Grasps]) -> None:
        for i, g in grasps.items():
            for name, value in zip(
                LABEL_MAPS, label_maps(g.params, g.positive, self.size, self.quality_mode), strict=True
            ):
                samples[name][i] = value

    def _write_grasps(self, src: h5py.Group, out: h5py.Group, edited: dict[int, Grasps]) -> None:
        old = self._offsets
        counts = np.diff(old)
        pieces: dict[str, list[np.ndarray]] = {name: [] for name in GRASP_FIELDS}
        start = 0  # first sample of the current run of unedited samples
        for i in sorted(edited):
            for name in GRASP_FIELDS:
                pieces[name] += [src[name][old[start] : old[i]], getattr(edited[i], name)]
            counts[i] = len(edited[i])
            start = i + 1
        for name in GRASP_FIELDS:
            pieces[name].append(src[name][old[start] : old[-1]])
        out.attrs.update(dict(src.attrs))
        _create_like(
            out, "offsets", src["offsets"], np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        )
        for name in GRASP_FIELDS:
            _create_like(out, name, src[name], np.concatenate(pieces[name]).astype(src[name].dtype))

    def _write_annotations(self, ann: h5py.Group, snapshot: Snapshot) -> None:
        reviewed, flagged, notes = self._reviewed.copy(), self._flagged.copy(), list(self._notes)
        for i, state in snapshot.states.items():
            reviewed[i], flagged[i], notes[i] = state.reviewed, state.flagged, state.note
        ann.attrs["written_by"] = "grasp-annotate (docs/annotate.md)"
        ann.create_dataset("reviewed", data=reviewed)
        ann.create_dataset("flagged", data=flagged)
        ann.create_dataset("note", data=np.asarray(notes, dtype=object), dtype=STR)
        entries = [*self.log(), *snapshot.log]
        log = ann.create_group("log")
        for name in LOG_FIELDS:
            values = [getattr(e, name) for e in entries]
            if name == "sample":
                log.create_dataset(name, data=np.asarray(values, np.int64))
            else:
                log.create_dataset(name, data=np.asarray(values, dtype=object), dtype=STR)


def _to_grasps(state: SampleState) -> Grasps:
    """The state's rectangles as stored arrays: source corners where kept, else drawn from params."""
    gs = state.grasps
    params = params_of(gs)
    corners = params_to_corners(params)
    for k, g in enumerate(gs):
        if g.corners is not None:
            corners[k] = np.reshape(g.corners, (4, 2))
    return Grasps(
        params=params.astype(np.float32),
        corners=corners.astype(np.float32),
        positive=np.asarray([g.positive for g in gs], bool),
        instance=np.asarray([g.instance for g in gs], np.int32),
        score=np.asarray([g.score for g in gs], np.float32),
    )


def _create_like(group: h5py.Group, name: str, like: h5py.Dataset, data: np.ndarray) -> None:
    """A dataset with the same dtype, chunks and filters as `like`, holding `data`."""
    ds = group.create_dataset(
        name,
        data=data,
        dtype=like.dtype,
        maxshape=(None, *like.shape[1:]),
        chunks=like.chunks or True,
        compression=like.compression,
        compression_opts=like.compression_opts,
        shuffle=like.shuffle,
    )
    ds.attrs.update(dict(like.attrs))
