"""A model's proposals for one sample, as `grasp-eval propose` writes them, and how unsure the model is.

Uncertainty (docs/annotate.md, "Model-assisted labelling") is the sum of three terms, each in [0, 1]:
- low confidence: 1 - the best proposal's score (scores clipped to [0, 1]);
- disagreement: for each detected object, the ratio of its second raw candidate's score to its first's times
  how different the two grasps are (the larger of the angle difference / 90 deg and the centre distance / the
  first's opening, capped at 1); the largest over the objects;
- unclear: the share of the detected objects' grasps (the first `objects` proposals; the rest are
  alternatives) whose fingers collide (the cascade's finger check: a detection without a clear grasp).
A sample without any proposal (nothing detected, or detections without a grasp) scores the maximum, 3.
Samples not computed yet have no uncertainty (the review order puts them last).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

MAX_UNCERTAINTY = 3.0


@dataclass(frozen=True)
class Proposal:
    """One proposed grasp: rank (1 = the model's best), (cx, cy, theta, opening, jaw), score, fingers clear."""

    rank: int
    params: tuple[float, float, float, float, float]
    score: float
    clear: bool = True


@dataclass(frozen=True)
class Proposals:
    """What a model proposes for one sample."""

    sample_id: str
    model: str  # the bundle's content id
    grasps: tuple[Proposal, ...]
    objects: int | None = None  # detected objects (None: the method has no detector)
    candidates: tuple = ()  # per object: its best raw candidates (score, u, v, theta, opening)
    key: str = ""  # what made them: model, --top, options, producer, image size (evaluate.propose.cache_key)
    content: str = ""  # the sample's content digest they were made on (graspdata.digest)

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> Proposals:
        """From one record line of `grasp-eval propose` (ValueError when malformed)."""
        try:
            rows = record["grasps"]
            clear = record.get("clear") or [True] * len(rows)
            grasps = tuple(
                Proposal(k, tuple(float(v) for v in row[:5]), float(row[5]), bool(c))
                for k, (row, c) in enumerate(zip(rows, clear, strict=True), 1)
            )
            candidates = tuple(
                tuple(tuple(float(v) for v in c) for c in per) for per in record.get("candidates") or ()
            )
            return cls(str(record["id"]), str(record["model"]), grasps, record.get("objects"), candidates,
                       str(record.get("key", "")), str(record.get("content", "")))  # fmt: skip
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ValueError(f"malformed proposal record ({type(exc).__name__}: {exc})") from None

    def record(self, sample: int) -> dict[str, Any]:
        """The record line this came from (for the cache file)."""
        return {
            "sample": sample,
            "id": self.sample_id,
            "model": self.model,
            "grasps": [[*p.params, p.score] for p in self.grasps],
            "clear": [p.clear for p in self.grasps],
            "objects": self.objects,
            "candidates": [list(map(list, per)) for per in self.candidates],
            "key": self.key,
            "content": self.content,
        }


def _difference(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """How different two candidates (score, u, v, theta, opening) are, in [0, 1]."""
    angle = abs(math.remainder(a[3] - b[3], math.pi)) / (math.pi / 2)
    centre = math.hypot(a[1] - b[1], a[2] - b[2]) / max(a[4], 1.0)
    return min(1.0, max(angle, centre))


def disagreement(p: Proposals) -> float:
    """The largest, over detected objects, of (second candidate's score / first's) x their difference."""
    worst = 0.0
    for per in p.candidates:
        if len(per) >= 2 and per[0][0] > 0:
            worst = max(worst, min(1.0, per[1][0] / per[0][0]) * _difference(per[0], per[1]))
    return worst


def uncertainty(p: Proposals) -> float:
    """How unsure the model is about a sample, 0 (sure) to 3 (the module's docstring)."""
    if not p.grasps:
        return MAX_UNCERTAINTY
    low = 1.0 - min(1.0, max(0.0, p.grasps[0].score))
    chosen = p.grasps[: p.objects] if p.objects else p.grasps  # each object's grasp; the rest: alternatives
    unclear = sum(not g.clear for g in chosen) / len(chosen)
    return low + disagreement(p) + unclear
