"""Where labels came from, read from the annotator's edit log (/annotations/log/action; docs/FORMAT.md).

A label made from a model's proposal is logged as `VERB proposal K of model ID: create ...` (VERB accept,
reject or edit; K the proposal's rank, 1 = best; ID the bundle's content id), one drawn or typed by hand as
`create ...`; undo and redo prefix the action with `undo: ` or `redo: `. Counts are net of undo and redo.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

import h5py

VERBS = ("accept", "reject", "edit")  # a positive label, a negative label, a positive label opened to edit
_PROPOSAL = re.compile(r"^(?:(undo|redo): )?(accept|reject|edit) proposal (\d+) of model ([0-9a-f]+): ")
_HAND = re.compile(r"^(?:(undo|redo): )?create (?:positive|negative) grasp ")


def proposal_prefix(verb: str, rank: int, model: str) -> str:
    """The start of the log action of a label made from proposal `rank` of `model`."""
    return f"{verb} proposal {rank} of model {model}: "


@dataclass(frozen=True)
class Origin:
    """What one log action did to a label's origin: +1 (made) or -1 (undone)."""

    kind: str  # accept, reject, edit or hand
    step: int
    rank: int = 0
    model: str = ""


def origin(action: str) -> Origin | None:
    """The origin an action records, or None for an action that makes no label."""
    if m := _PROPOSAL.match(action):
        return Origin(m[2], -1 if m[1] == "undo" else 1, int(m[3]), m[4])
    if m := _HAND.match(action):
        return Origin("hand", -1 if m[1] == "undo" else 1)
    return None


def handled(actions: Iterable[str]) -> set[tuple[str, int]]:
    """(model, rank) of the proposals of one sample that are labels now (net of undo and redo)."""
    net: Counter[tuple[str, int]] = Counter()
    for action in actions:
        o = origin(action)
        if o is not None and o.kind != "hand":
            net[(o.model, o.rank)] += o.step
    return {key for key, n in net.items() if n > 0}


def label_origins(actions: Iterable[str]) -> dict[str, object]:
    """Labels by origin (accept, edit, reject: from proposals; hand), net of undo, and the models named."""
    counts: Counter[str] = Counter()
    models: set[str] = set()
    for action in actions:
        o = origin(action)
        if o is not None:
            counts[o.kind] += o.step
            models |= {o.model} - {""}
    return {"accepted": counts["accept"], "edited": counts["edit"], "rejected": counts["reject"],
            "by_hand": counts["hand"], "models": sorted(models)}  # fmt: skip


def file_origins(h5: h5py.File) -> dict[str, object] | None:
    """label_origins of an open file's edit log; None when the file has none."""
    ds = h5.get("annotations/log/action")
    if ds is None:
        return None
    return label_origins(s.decode() if isinstance(s, bytes) else str(s) for s in ds[:])
