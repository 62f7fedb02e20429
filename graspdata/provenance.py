"""Where labels came from, read from the annotator's edit log (/annotations/log/action; docs/FORMAT.md).

A label made from a model's proposal is logged as `VERB proposal K of model ID: create ...` (VERB accept,
reject or edit; K the proposal's rank, 1 = best; ID the bundle's content id), one drawn or typed by hand as
`create ...`; the other edits name a label by its index in the sample's list at that moment (`move grasp 3 to
...`, `delete grasp 3`, `duplicate grasp 3 as grasp 5`, `copy 2 grasps from ID`); undo and redo prefix the
action with `undo: ` or `redo: `. Each sample's log is replayed on its labels, so the counts are of the labels
in the file now: a deleted label is not counted (and its proposal is open again), a duplicate or copy is by
hand, a label from a proposal later moved, rotated, set or toggled is edited.
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

import h5py
import numpy as np

VERBS = ("accept", "reject", "edit")  # a positive label, a negative label, a positive label opened to edit
_STEP = re.compile(r"^(undo|redo): ")
_PROPOSAL = re.compile(r"^(accept|reject|edit) proposal (\d+) of model ([0-9a-f]+): create ")
_HAND = re.compile(r"^create (?:positive|negative) grasp ")
_DUPLICATE = re.compile(r"^duplicate grasp \d+ as grasp ")
_COPY = re.compile(r"^copy (\d+) grasps from ")
_DELETE = re.compile(r"^delete grasp (\d+)$")
_CHANGE = re.compile(r"^(?:move|rotate|set|mark) grasp (\d+) ")


def proposal_prefix(verb: str, rank: int, model: str) -> str:
    """The start of the log action of a label made from proposal `rank` of `model`."""
    return f"{verb} proposal {rank} of model {model}: "


@dataclass(eq=False)
class Label:
    """One label of a sample during the replay: its origin and whether it was changed since."""

    kind: str  # source (in the file before the log), accept, reject, edit (from a proposal) or hand
    model: str = ""
    rank: int = 0
    changed: bool = False


@dataclass
class Effect:
    """What one logged edit did to the labels (so that undo and redo can revert and repeat it)."""

    action: str
    added: list[Label] = field(default_factory=list)
    removed: list[tuple[int, Label]] = field(default_factory=list)
    changed: list[tuple[Label, bool]] = field(default_factory=list)  # the label, its flag before


def _made(action: str) -> list[Label]:
    """The labels an action creates (none for one that creates nothing)."""
    if m := _PROPOSAL.match(action):
        return [Label(m[1], m[3], int(m[2]))]
    if _HAND.match(action) or _DUPLICATE.match(action):
        return [Label("hand")]
    if m := _COPY.match(action):
        return [Label("hand") for _ in range(int(m[1]))]
    return []


def _delta(action: str) -> int:
    """How many labels an action adds (negative: removes)."""
    return len(_made(action)) - bool(_DELETE.match(action))


class Replay:
    """A sample's labels, replayed from its logged actions on the labels it had before them."""

    def __init__(self, before: int = 0):
        self.labels = [Label("source") for _ in range(before)]
        self._done: list[Effect] = []
        self._undone: list[Effect] = []

    def __call__(self, text: str) -> None:
        m = _STEP.match(text)
        action = text[m.end() :] if m else text
        if m is None:
            self._done.append(self._apply(action))
            self._undone.clear()
        elif m[1] == "undo":
            if (effect := _latest(self._done, action)) is not None:
                self._revert(effect)
                self._undone.append(effect)
        elif (effect := _latest(self._undone, action)) is not None:
            self._repeat(effect)
            self._done.append(effect)

    def _apply(self, action: str) -> Effect:
        effect = Effect(action, added=_made(action))
        self.labels.extend(effect.added)
        if (m := _DELETE.match(action)) and int(m[1]) < len(self.labels):
            k = int(m[1])
            effect.removed.append((k, self.labels.pop(k)))
        elif (m := _CHANGE.match(action)) and int(m[1]) < len(self.labels):
            label = self.labels[int(m[1])]
            effect.changed.append((label, label.changed))
            label.changed = True
        return effect

    def _revert(self, effect: Effect) -> None:
        self.labels = [g for g in self.labels if all(g is not a for a in effect.added)]
        for k, label in effect.removed:
            self.labels.insert(min(k, len(self.labels)), label)
        for label, before in effect.changed:
            label.changed = before

    def _repeat(self, effect: Effect) -> None:
        self.labels.extend(effect.added)
        self.labels = [g for g in self.labels if all(g is not r for _, r in effect.removed)]
        for label, _ in effect.changed:
            label.changed = True


def _latest(effects: list[Effect], action: str) -> Effect | None:
    """Remove and return the latest effect of this action (None: the log does not have it)."""
    for k in range(len(effects) - 1, -1, -1):
        if effects[k].action == action:
            return effects.pop(k)
    return None


def replay(actions: Iterable[str], now: int | None = None) -> list[Label]:
    """A sample's labels after its actions; `now` (the labels it has now) gives how many it had before them."""
    actions = list(actions)
    net = 0
    for text in actions:
        m = _STEP.match(text)
        net += -_delta(text[m.end() :]) if m and m[1] == "undo" else _delta(text[m.end() :] if m else text)
    state = Replay(max(0, now - net) if now is not None else 0)
    for text in actions:
        state(text)
    return state.labels


def _kind(label: Label) -> str:
    """The origin a label is counted under: accepted (unchanged), edited (changed), rejected, by hand."""
    if label.kind in ("accept", "edit"):
        return "edited" if label.changed else "accepted"
    return {"reject": "rejected", "hand": "by_hand"}.get(label.kind, "source")


def handled(actions: Iterable[str], now: int | None = None) -> set[tuple[str, int]]:
    """(model, rank) of the proposals of one sample that are labels now."""
    return {(g.model, g.rank) for g in replay(actions, now) if g.kind in VERBS}


def label_origins(
    per_sample: dict[int, list[str]], counts: dict[int, int] | None = None
) -> dict[str, object]:
    """Labels that exist now, by origin, over samples' actions (`counts`: each sample's labels now)."""
    totals: Counter[str] = Counter()
    models: set[str] = set()
    for i, actions in per_sample.items():
        for label in replay(actions, None if counts is None else counts.get(i, 0)):
            totals[_kind(label)] += 1
            models |= {label.model} - {""}
    return {"accepted": totals["accepted"], "edited": totals["edited"], "rejected": totals["rejected"],
            "by_hand": totals["by_hand"], "models": sorted(models)}  # fmt: skip


def file_origins(h5: h5py.File) -> dict[str, object] | None:
    """label_origins of an open file's edit log; None when the file has none."""
    group = h5.get("annotations/log")
    if group is None or "action" not in group:
        return None
    per_sample: dict[int, list[str]] = defaultdict(list)
    for i, s in zip(group["sample"][:].tolist(), group["action"][:], strict=True):
        per_sample[int(i)].append(s.decode() if isinstance(s, bytes) else str(s))
    offsets = np.asarray(h5["grasps/offsets"][:]) if "grasps/offsets" in h5 else np.zeros(1, np.int64)
    counts = {i: int(offsets[i + 1] - offsets[i]) for i in per_sample if 0 <= i < len(offsets) - 1}
    return label_origins(per_sample, counts)
