"""The edit model: each sample's grasps and review state as immutable values, changed only by commands.

Every change is a command applied to one sample; the model keeps, per client, an unlimited undo and redo
history of (before, after) snapshots and an edit log entry per change. No viser and no HDF5 here: originals
come from a `Source` (annotate.store.Store reads them from the unified file).
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import defaultdict
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from typing import Protocol

import numpy as np

from graspdata.geometry import normalize_angle
from graspdata.provenance import VERBS, proposal_prefix

_uids = itertools.count(1)
PARAM_NAMES = ("cx", "cy", "theta", "opening", "jaw")  # the order of Grasp.params


def _normal_theta(theta: float) -> float:
    """theta reduced to [0, pi), also after rounding to the file's float32."""
    value = float(np.float32(normalize_angle(float(theta))))
    return 0.0 if value >= math.pi else value


class EditError(ValueError):
    """An edit that cannot be made (shown to the user as a notification)."""


@dataclass(frozen=True)
class Grasp:
    """One rectangle (cx, cy, theta, opening, jaw) in pixels and radians, as docs/FORMAT.md defines it."""

    cx: float
    cy: float
    theta: float
    opening: float
    jaw: float
    positive: bool = True
    instance: int = -1
    score: float = 1.0
    corners: tuple[float, ...] | None = None  # the source corners (8 floats), kept while untouched
    uid: int = field(default_factory=lambda: next(_uids), compare=False)

    @classmethod
    def make(
        cls,
        cx: float,
        cy: float,
        theta: float,
        opening: float,
        jaw: float,
        positive: bool = True,
        instance: int = -1,
    ) -> Grasp:
        """A new rectangle with normalised values (`instance`: the object it belongs to, -1 unknown)."""
        values = (cx, cy, theta, opening, jaw)
        if not all(math.isfinite(v) for v in values):
            raise EditError(f"rectangle values must be finite, not {values}")
        return cls(
            float(cx),
            float(cy),
            _normal_theta(theta),
            abs(float(opening)),
            abs(float(jaw)),
            bool(positive),
            int(instance),
            score=float(positive),
        )

    @classmethod
    def between(cls, finger_a: tuple[float, float], finger_b: tuple[float, float], jaw: float) -> Grasp:
        """The rectangle whose fingers sit at the two given pixel positions."""
        (ua, va), (ub, vb) = finger_a, finger_b
        theta = math.atan2(-(vb - va), ub - ua)  # counter-clockwise on screen, v down
        return cls.make((ua + ub) / 2, (va + vb) / 2, theta, math.hypot(ub - ua, vb - va), jaw)

    @property
    def params(self) -> tuple[float, float, float, float, float]:
        return (self.cx, self.cy, self.theta, self.opening, self.jaw)

    def changed(self, **values: float) -> Grasp:
        """The same rectangle (same uid) with new geometry; its source corners are dropped."""
        merged = dict(zip(PARAM_NAMES, self.params, strict=True)) | values
        new = Grasp.make(**merged)
        return replace(self, **{k: getattr(new, k) for k in merged}, corners=None)


def params_of(grasps: Iterable[Grasp]) -> np.ndarray:
    """(M, 5) float64 parameters (cx, cy, theta, opening, jaw) of rectangles, M possibly 0."""
    return np.asarray([g.params for g in grasps], np.float64).reshape(-1, 5)


@dataclass(frozen=True)
class SampleState:
    """Everything the annotator edits about one sample."""

    grasps: tuple[Grasp, ...] = ()
    reviewed: bool = False
    flagged: bool = False
    note: str = ""

    def find(self, uid: int) -> int:
        """Index of the rectangle with this uid (EditError when another client deleted it)."""
        for k, g in enumerate(self.grasps):
            if g.uid == uid:
                return k
        raise EditError("that rectangle no longer exists (deleted meanwhile?)")

    def grasp(self, uid: int) -> Grasp:
        return self.grasps[self.find(uid)]

    def with_grasps(self, grasps: tuple[Grasp, ...] | list[Grasp]) -> SampleState:
        return replace(self, grasps=tuple(grasps))

    def replaced(self, uid: int, grasp: Grasp) -> SampleState:
        k = self.find(uid)
        return self.with_grasps((*self.grasps[:k], grasp, *self.grasps[k + 1 :]))


# ----------------------------------------------------------------------------------------------- commands


class Command:
    """An edit of one sample: `apply` maps a state to the new state, `describe` says what it did."""

    def apply(self, state: SampleState) -> SampleState:
        raise NotImplementedError

    def describe(self, state: SampleState) -> str:
        raise NotImplementedError


def _label(state: SampleState, uid: int) -> str:
    return f"grasp {state.find(uid)}"


def _fmt(*values: float) -> str:
    return ", ".join(f"{v:.1f}" for v in values)


@dataclass(frozen=True)
class Create(Command):
    grasp: Grasp

    def apply(self, state: SampleState) -> SampleState:
        return state.with_grasps((*state.grasps, self.grasp))

    def describe(self, state: SampleState) -> str:
        g = self.grasp
        sign = "positive" if g.positive else "negative"
        return f"create {sign} grasp {len(state.grasps)} at ({_fmt(g.cx, g.cy)}) theta {math.degrees(g.theta):.1f} deg opening {g.opening:.1f} jaw {g.jaw:.1f}"


@dataclass(frozen=True)
class FromProposal(Command):
    """A label made from a model's proposal, stored as a hand-made one; the log names the proposal and model."""

    grasp: Grasp
    verb: str  # accept (positive), reject (negative) or edit (positive, opened for editing)
    rank: int  # 1 = the model's best
    model: str  # the bundle's content id

    @classmethod
    def make(
        cls, params: Iterable[float], verb: str, rank: int, model: str, instance: int = -1
    ) -> FromProposal:
        if verb not in VERBS:
            raise EditError(f"a proposal is accepted, rejected or edited, not {verb!r}")
        cx, cy, theta, opening, jaw = list(params)[:5]
        grasp = Grasp.make(cx, cy, theta, opening, jaw, positive=verb != "reject", instance=instance)
        return cls(grasp, verb, rank, model)

    def apply(self, state: SampleState) -> SampleState:
        return Create(self.grasp).apply(state)

    def describe(self, state: SampleState) -> str:
        return proposal_prefix(self.verb, self.rank, self.model) + Create(self.grasp).describe(state)


@dataclass(frozen=True)
class Move(Command):
    uid: int
    cx: float
    cy: float

    def apply(self, state: SampleState) -> SampleState:
        return state.replaced(self.uid, state.grasp(self.uid).changed(cx=self.cx, cy=self.cy))

    def describe(self, state: SampleState) -> str:
        return f"move {_label(state, self.uid)} to ({_fmt(self.cx, self.cy)})"


@dataclass(frozen=True)
class Rotate(Command):
    uid: int
    theta: float

    def apply(self, state: SampleState) -> SampleState:
        return state.replaced(self.uid, state.grasp(self.uid).changed(theta=self.theta))

    def describe(self, state: SampleState) -> str:
        return f"rotate {_label(state, self.uid)} to {math.degrees(_normal_theta(self.theta)):.1f} deg"


@dataclass(frozen=True)
class Set(Command):
    """Set some of a rectangle's values (None leaves one as it is)."""

    uid: int
    cx: float | None = None
    cy: float | None = None
    theta: float | None = None
    opening: float | None = None
    jaw: float | None = None

    def values(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in PARAM_NAMES if getattr(self, k) is not None}

    def apply(self, state: SampleState) -> SampleState:
        return state.replaced(self.uid, state.grasp(self.uid).changed(**self.values()))

    def describe(self, state: SampleState) -> str:
        shown = {k: math.degrees(v) if k == "theta" else v for k, v in self.values().items()}
        return f"set {_label(state, self.uid)} " + " ".join(f"{k}={v:.1f}" for k, v in shown.items())


@dataclass(frozen=True)
class Toggle(Command):
    """Positive <-> negative; the score follows the label (1 or 0)."""

    uid: int

    def apply(self, state: SampleState) -> SampleState:
        g = state.grasp(self.uid)
        return state.replaced(self.uid, replace(g, positive=not g.positive, score=float(not g.positive)))

    def describe(self, state: SampleState) -> str:
        g = state.grasp(self.uid)
        return f"mark {_label(state, self.uid)} {'negative' if g.positive else 'positive'}"


@dataclass(frozen=True)
class Duplicate(Command):
    """A copy beside the original, shifted by one jaw width across the closing axis."""

    uid: int

    def apply(self, state: SampleState) -> SampleState:
        g = state.grasp(self.uid)
        shift = max(g.jaw, 4.0)
        copy = replace(g, uid=next(_uids)).changed(
            cx=g.cx + shift * math.sin(g.theta), cy=g.cy + shift * math.cos(g.theta)
        )
        return state.with_grasps((*state.grasps, copy))

    def describe(self, state: SampleState) -> str:
        return f"duplicate {_label(state, self.uid)} as grasp {len(state.grasps)}"


@dataclass(frozen=True)
class Delete(Command):
    uid: int

    def apply(self, state: SampleState) -> SampleState:
        k = state.find(self.uid)
        return state.with_grasps(state.grasps[:k] + state.grasps[k + 1 :])

    def describe(self, state: SampleState) -> str:
        return f"delete {_label(state, self.uid)}"


@dataclass(frozen=True)
class CopyFrom(Command):
    """Append copies of another sample's rectangles (objects unknown here: instance -1)."""

    grasps: tuple[Grasp, ...]
    source: str

    def apply(self, state: SampleState) -> SampleState:
        copies = tuple(replace(g, uid=next(_uids), instance=-1) for g in self.grasps)
        return state.with_grasps(state.grasps + copies)

    def describe(self, state: SampleState) -> str:
        return f"copy {len(self.grasps)} grasps from {self.source}"


@dataclass(frozen=True)
class Review(Command):
    """Set the review marks (None leaves one as it is)."""

    reviewed: bool | None = None
    flagged: bool | None = None
    note: str | None = None

    def apply(self, state: SampleState) -> SampleState:
        values = {
            k: getattr(self, k) for k in ("reviewed", "flagged", "note") if getattr(self, k) is not None
        }
        return replace(state, **values)

    def describe(self, state: SampleState) -> str:
        parts = []
        if self.reviewed is not None:
            parts.append("mark reviewed" if self.reviewed else "mark not reviewed")
        if self.flagged is not None:
            parts.append("flag" if self.flagged else "unflag")
        if self.note is not None:
            parts.append(f"note {self.note!r}")
        return ", ".join(parts) or "review (no change)"


# ------------------------------------------------------------------------------------------------- model


def rebase(current: SampleState, done: SampleState, wanted: SampleState) -> SampleState:
    """`current` with the change from `done` to `wanted` made to it (how undo and redo work).

    Other clients may have edited the sample since: their changes stay. Where they changed the same
    rectangle or review mark, the step is refused (EditError).
    """
    if current is done:
        return wanted
    old = {g.uid: g for g in done.grasps}
    new = {g.uid: g for g in wanted.grasps}
    grasps = []
    for g in current.grasps:
        touched = g.uid in old and (g.uid not in new or new[g.uid] != old[g.uid])
        if touched and g != old[g.uid]:
            raise EditError(f"grasp {len(grasps)} was changed since by another client")
        if not (g.uid in old and g.uid not in new):
            grasps.append(new.get(g.uid, g))
    present = {g.uid for g in current.grasps}
    if any(u in new and new[u] != g and u not in present for u, g in old.items()):
        raise EditError("a rectangle it changed was deleted since by another client")
    for k, g in enumerate(wanted.grasps):
        if g.uid not in old and g.uid not in present:
            grasps.insert(min(k, len(grasps)), g)
    marks = {}
    for name in ("reviewed", "flagged", "note"):
        if getattr(done, name) != getattr(wanted, name):
            if getattr(current, name) != getattr(done, name):
                raise EditError(f"the {name} mark was changed since by another client")
            marks[name] = getattr(wanted, name)
    return replace(current, grasps=tuple(grasps), **marks)


class Source(Protocol):
    """Where original states come from."""

    ids: list[str]

    def load(self, i: int) -> SampleState: ...

    def summary(self) -> Summary: ...


@dataclass
class Summary:
    """Per-sample figures the filters and the progress count need, (N,) arrays."""

    grasps: np.ndarray  # int
    negatives: np.ndarray  # int
    reviewed: np.ndarray  # bool
    flagged: np.ndarray  # bool

    def update(self, i: int, state: SampleState) -> None:
        self.grasps[i] = len(state.grasps)
        self.negatives[i] = sum(not g.positive for g in state.grasps)
        self.reviewed[i] = state.reviewed
        self.flagged[i] = state.flagged


FILTERS: dict[str, Callable[[Summary], np.ndarray]] = {
    "all samples": lambda s: np.ones(len(s.grasps), bool),
    "no grasps": lambda s: s.grasps == 0,
    "has negatives": lambda s: s.negatives > 0,
    "flagged": lambda s: s.flagged,
    "not yet reviewed": lambda s: ~s.reviewed,
}


@dataclass(frozen=True)
class LogEntry:
    time: str  # UTC ISO 8601
    client: str
    sample: int
    sample_id: str
    action: str


@dataclass(frozen=True)
class Edit:
    """One applied change: the sample's state before and after it."""

    sample: int
    before: SampleState
    after: SampleState
    what: str


@dataclass(frozen=True)
class Snapshot:
    """The unsaved part of the model at one moment: edited states and new log entries."""

    version: int
    states: dict[int, SampleState]
    log: tuple[LogEntry, ...]


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class Annotations:
    """All samples' editable state. Thread-safe: one lock serialises every edit, undo, redo and snapshot."""

    def __init__(self, source: Source, readonly: bool = False):
        self.source = source
        self.readonly = readonly
        self.version = 0
        self._lock = threading.RLock()
        self._states: dict[int, SampleState] = {}
        self._edited: set[int] = set()
        self._undo: dict[Hashable, list[Edit]] = defaultdict(list)
        self._redo: dict[Hashable, list[Edit]] = defaultdict(list)
        self._log: list[LogEntry] = []
        self._summary = source.summary()
        self._listeners: list[Callable[[int], None]] = []

    def __len__(self) -> int:
        return len(self.source.ids)

    @property
    def ids(self) -> list[str]:
        return self.source.ids

    @property
    def dirty(self) -> bool:
        """Whether anything (an edit or a log entry) is not on disk yet."""
        with self._lock:
            return bool(self._edited or self._log)

    @property
    def unsaved(self) -> int:
        """How many samples have unsaved changes."""
        return len(self._edited)

    def on_change(self, callback: Callable[[int], None]) -> None:
        """Call `callback(sample_index)` after every change of a sample (from the thread that made it)."""
        self._listeners.append(callback)

    def state(self, i: int) -> SampleState:
        with self._lock:
            if i not in self._states:
                if not 0 <= i < len(self):
                    raise EditError(f"no sample {i} (0..{len(self) - 1})")
                self._states[i] = self.source.load(i)
            return self._states[i]

    def apply(self, i: int, command: Command, client: Hashable = "local", author: str | None = None) -> Edit:
        """Apply a command to sample i on behalf of a client (undoable by it); `author` names it in the log."""
        with self._lock:
            if self.readonly:
                raise EditError("the file is open read-only")
            before = self.state(i)
            what = command.describe(before)
            edit = Edit(i, before, command.apply(before), what)
            self._set(edit.sample, edit.after, author or str(client), what)
            self._undo[client].append(edit)
            self._redo[client].clear()
        self._notify(i)
        return edit

    def undo(self, client: Hashable = "local", author: str | None = None) -> Edit | None:
        """Revert the client's latest edit (others' later edits stay); None when it has none."""
        return self._step(client, author, self._undo, self._redo, "undo", lambda e: (e.after, e.before))

    def redo(self, client: Hashable = "local", author: str | None = None) -> Edit | None:
        """Re-apply the client's latest undone edit; None when there is none."""
        return self._step(client, author, self._redo, self._undo, "redo", lambda e: (e.before, e.after))

    def _step(self, client, author, source, target, verb: str, ends) -> Edit | None:
        with self._lock:
            if not source[client]:
                return None
            edit = source[client].pop()
            done, wanted = ends(edit)
            try:
                state = rebase(self.state(edit.sample), done, wanted)
            except EditError as exc:
                raise EditError(f"cannot {verb} {edit.what!r}: {exc}") from None
            self._set(edit.sample, state, author or str(client), f"{verb}: {edit.what}")
            target[client].append(edit)
        self._notify(edit.sample)
        return edit

    def history(self, client: Hashable = "local") -> tuple[int, int]:
        """How many steps the client can undo and redo."""
        with self._lock:
            return len(self._undo[client]), len(self._redo[client])

    def _set(self, i: int, state: SampleState, author: str, what: str) -> None:
        self._states[i] = state
        self._edited.add(i)
        self._summary.update(i, state)
        self._log.append(LogEntry(_now(), author, i, self.ids[i], what))
        self.version += 1

    def _notify(self, i: int) -> None:
        for callback in self._listeners:
            callback(i)

    def unsaved_actions(self, i: int) -> list[str]:
        """The actions logged for sample i since the last save."""
        with self._lock:
            return [e.action for e in self._log if e.sample == i]

    def matching(self, name: str) -> np.ndarray:
        """Indices of the samples a filter (one of FILTERS) selects."""
        with self._lock:
            return np.flatnonzero(FILTERS[name](self._summary))

    def progress(self) -> tuple[int, int]:
        """(reviewed, total)."""
        with self._lock:
            return int(self._summary.reviewed.sum()), len(self)

    def snapshot(self) -> Snapshot:
        with self._lock:
            return Snapshot(self.version, {i: self._states[i] for i in self._edited}, tuple(self._log))

    def saved(self, snapshot: Snapshot) -> None:
        """The snapshot is on disk: forget what it covered, keep what changed after it."""
        with self._lock:
            self._edited = {i for i in self._edited if self._states[i] is not snapshot.states.get(i)}
            del self._log[: len(snapshot.log)]
