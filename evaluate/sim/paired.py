"""Two methods on the same scenes, compared pair by pair: every method of a trial run scores the same scenes, so
their difference is measured more sharply than two overlapping intervals show.

A per-scene kind (single, multiple, occluded: its retrieval) gives one outcome per scene and method; the exact
McNemar test asks whether the scenes only the reference succeeded in and those only the other method did could be
an even split. A clutter round gives many attempts; the difference in success per attempt (reference minus
method) gets a paired bootstrap interval over the rounds, each resample drawing the same rounds for both.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from evaluate.sim.report import PER_SCENE, RETRIEVAL, by_scene, grouped

RESAMPLES = 4000
SEED = 0  # the bootstrap's generator: the same trials give the same interval
MIN_ROUNDS = 10  # fewer clutter rounds get no interval: a percentile bootstrap of a handful is too narrow


def mcnemar_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p: twice the binomial(n, 1/2) tail of the smaller count, at most 1 (1 when n = 0);
    scipy.stats.binomtest(only_a, only_a + only_b).pvalue gives the same."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2**n
    return min(1.0, 2 * tail)


def scene_outcomes(rows: list[dict], kind: str) -> dict[int, bool]:
    """Scene index -> success: an occluded scene's retrieval (its last attempt), else the scene's one attempt."""
    last = -1 if kind == RETRIEVAL else 0
    return {i: bool(attempts[last]["success"]) for i, attempts in by_scene(rows).items()}


def round_counts(rows: list[dict]) -> dict[int, tuple[int, int, int]]:
    """Clutter round index -> (successes, attempts, objects placed)."""
    return {i: (sum(bool(r["success"]) for r in attempts), len(attempts), int(attempts[0].get("objects", 0)))
            for i, attempts in by_scene(rows).items()}  # fmt: skip


def per_scene(a: dict[int, bool], b: dict[int, bool]) -> dict:
    """The scenes both ran: how many only `a` and only `b` succeeded in, and McNemar's p."""
    common = sorted(a.keys() & b.keys())
    only_a = sum(a[i] and not b[i] for i in common)
    only_b = sum(b[i] and not a[i] for i in common)
    return {
        "scenes": len(common),
        "only_reference": only_a,
        "only_method": only_b,
        "p": mcnemar_p(only_a, only_b),
    }


def per_attempt(a: dict[int, tuple[int, int, int]], b: dict[int, tuple[int, int, int]]) -> dict:
    """Over the rounds both ran: success per attempt of `a` minus `b`, and the share of placed objects cleared
    of `a` minus `b` (its denominator the same for both), each pooled, with paired bootstrap 95% intervals (None
    below MIN_ROUNDS rounds, too few to resample)."""
    common = sorted(a.keys() & b.keys())
    counts = np.array([[*a[i], *b[i]] for i in common], dtype=float).reshape(-1, 6)  # sa, na, oa, sb, nb, ob
    out: dict = {"rounds": len(common), "difference": None, "ci": None, "cleared": None, "cleared_ci": None}
    if not common:
        return out
    total = counts.sum(axis=0)
    out["difference"] = float(total[0] / total[1] - total[3] / total[4])
    if total[2] > 0:
        out["cleared"] = float((total[0] - total[3]) / total[2])
    if len(common) < MIN_ROUNDS:
        return out
    picks = np.random.default_rng(SEED).integers(len(common), size=(RESAMPLES, len(common)))
    sums = counts[picks].sum(axis=1)  # every round has an attempt, so no sum of attempts is 0
    out["ci"] = _interval(sums[:, 0] / sums[:, 1] - sums[:, 3] / sums[:, 4])
    if total[2] > 0:
        out["cleared_ci"] = _interval((sums[:, 0] - sums[:, 3]) / sums[:, 2])
    return out


def _interval(values: np.ndarray) -> list[float]:
    lo, hi = np.percentile(values, [2.5, 97.5])
    return [float(lo), float(hi)]


def compare(trials: list[dict], kinds: list[str], methods: list[str], camera: str) -> dict:
    """{"reference": the cascade (else the first method), kind: {method: per_scene or per_attempt}} over the
    trials placed by `camera`; empty where fewer than two methods ran."""
    if len(methods) < 2:
        return {}
    reference = "cascade" if "cascade" in methods else methods[0]
    groups = grouped(trials)
    out: dict = {"reference": reference}
    for kind in kinds:
        ref = groups.get((kind, reference, camera))
        if not ref:
            continue
        out[kind] = {}
        for m in methods:
            rows = groups.get((kind, m, camera))
            if m == reference or not rows:
                continue
            if kind in PER_SCENE:
                out[kind][m] = per_scene(scene_outcomes(ref, kind), scene_outcomes(rows, kind))
            else:
                out[kind][m] = per_attempt(round_counts(ref), round_counts(rows))
    return out


def _points(value: float, ci: list[float] | None) -> str:
    interval = f" [{100 * ci[0]:+.1f}, {100 * ci[1]:+.1f}]" if ci else ""
    return f"{100 * value:+.1f}{interval}"


def _cell(result: dict | None) -> str:
    if result is None:
        return "-"
    if "p" in result:
        return f"{result['only_reference']} / {result['only_method']}, p = {result['p']:.2g}"
    if result["difference"] is None:
        return "-"
    text = f"{_points(result['difference'], result['ci'])} per attempt"
    if result.get("cleared") is not None:
        text += f", {_points(result['cleared'], result.get('cleared_ci'))} cleared"
    few = "" if result["ci"] else ", too few for an interval"
    return f"{text} ({result['rounds']} rounds{few})"


def explained(paired: dict) -> str:
    """What the table's cells are."""
    reference = paired["reference"]
    return (f"Per-scene kinds: scenes only {reference} succeeded in / only the method did, and the exact McNemar p of "
            f"that split. Clutter: {reference}'s success per attempt minus the method's, and its share of the "
            "placed objects cleared minus the method's, in points, with paired bootstrap 95% intervals over the "
            f"rounds (none below {MIN_ROUNDS} rounds). The p values and intervals are not corrected for the "
            "number of comparisons.")  # fmt: skip


def table(paired: dict, label: Callable[[str], str] = str) -> list[str]:
    """Per method (named by `label`) and kind, the scenes only the reference / only the method succeeded in with
    McNemar's p, and clutter's difference per attempt with its interval; [] with nothing to compare."""
    kinds = [k for k in paired if k != "reference"]
    methods = list(dict.fromkeys(m for k in kinds for m in paired[k]))
    if not methods:
        return []
    lines = ["| method | " + " | ".join(kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
    return lines + [
        f"| {label(m)} | " + " | ".join(_cell(paired[k].get(m)) for k in kinds) + " |" for m in methods
    ]


def markdown(paired: dict) -> list[str]:
    """The section of `grasp-eval sim`'s table.md: a heading, what the cells are, the table."""
    rows = table(paired)
    if not rows:
        return []
    return [f"## Paired against {paired['reference']} (the same scenes)", "", explained(paired), "", *rows]
