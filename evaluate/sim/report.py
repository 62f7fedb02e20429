"""Trial records as the paper's Table III: per scene kind and method, successes, attempts, the success rate with
its Wilson 95% interval and the failure reasons; for occluded scenes the retrieval rate (the target lifted within
the attempt budget) with the first attempt's rate beside it; for clutter also the share of placed objects cleared
(VGN's declutter rate). The JSON summary, markdown and CSV tables.

The units differ: single, multiple and occluded scenes give one outcome each (a rate per scene: an occluded
scene's is its retrieval), a clutter round is many attempts (a rate per attempt, and the share cleared). So the
tables average only the per-scene kinds and give clutter's two figures beside that mean, never inside it.
"""

from __future__ import annotations

import csv
import io
import statistics
from collections import Counter

from evaluate.sim.trials import FAILURES, PLACEMENTS
from evaluate.stats import wilson_interval

PER_SCENE = ("single", "multiple", "occluded")  # kinds of one outcome per scene
RETRIEVAL = "occluded"  # the kind whose scenes are target retrievals (several attempts, one outcome)
TUNING_SEEDS = {  # trial seeds that decided something (docs/sim-eval.md, "Seeds and folds")
    0: "the occluded selection, the click and the retrieval rule",
    5: "q_sigma, point_margin and the central-third labels",
    7: "GR-ConvNet's demo recipe",
}
REASON_COLUMNS = {
    "nothing_grasped": "missed",
    "slipped": "slipped",
    "collision": "collision",
    "no_grasp_found": "no grasp",
    "wrong_object": "wrong object",
}


SEEN_SEEDS = {  # trial seeds no decision rested on, but looked at beside one: how many
    1000: "two",  # the CPU presets' float32 detector and GR-ConvNet's undecayed rate, on 2026-12-24
}


def seed_note(seed: int | None) -> str:
    """'' for a trial seed no decision used or looked at; else what it chose (selection figures) or was seen
    beside."""
    if seed in TUNING_SEEDS:
        return f" (a tuning seed, which chose {TUNING_SEEDS[seed]}: selection figures)"
    if seed in SEEN_SEEDS:
        where = 'docs/sim-eval.md, "Seeds and folds"'
        return f" (seen beside {SEEN_SEEDS[seed]} decisions that rested on other data: {where})"
    return ""


def entry(rows: list[dict], clutter: bool) -> dict:
    """successes, attempts, rate, ci, reasons (failures counted); for clutter cleared, rounds, objects."""
    successes, attempts = sum(r["success"] for r in rows), len(rows)
    lo, hi = wilson_interval(successes, attempts)
    reasons = Counter(r["reason"] for r in rows)
    out = {
        "successes": successes,
        "attempts": attempts,
        "rate": successes / attempts if attempts else None,
        "ci": [lo, hi] if attempts else None,
        "reasons": {r: reasons[r] for r in FAILURES},
        "below_threshold": sum(bool(r.get("below_threshold")) for r in rows),
    }
    if clutter:
        placed = {r["index"]: r["objects"] for r in rows}
        objects = sum(placed.values())
        out.update(cleared=successes / objects if objects else None, rounds=len(placed), objects=objects)
    return out


def grouped(trials: list[dict]) -> dict[tuple[str, str, str], list[dict]]:
    """The trial rows by (kind, method, camera)."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in trials:
        groups.setdefault((r["kind"], r["method"], r["camera"]), []).append(r)
    return groups


def by_scene(rows: list[dict]) -> dict[int, list[dict]]:
    """One method's rows of one kind by scene (or clutter round) index, each scene's in attempt order."""
    scenes: dict[int, list[dict]] = {}
    for r in sorted(rows, key=lambda r: (r["index"], r["attempt"])):
        scenes.setdefault(r["index"], []).append(r)
    return scenes


def retrieval_entry(rows: list[dict]) -> dict:
    """Per scene one retrieval: entry() of the scenes' last attempts (successes = targets lifted, attempts =
    scenes, reasons = why the failed ones ended), first_attempt (rate), first_attempt_ci, first_successes, and
    grasp_attempts (every attempt made)."""
    rounds = by_scene(rows)
    out = entry([attempts[-1] for attempts in rounds.values()], clutter=False)
    first = sum(attempts[0]["success"] for attempts in rounds.values())
    n = len(rounds)
    lo, hi = wilson_interval(first, n)
    out.update(
        first_attempt=first / n if n else None,
        first_attempt_ci=[lo, hi] if n else None,
        first_successes=first,
        grasp_attempts=len(rows),
        below_threshold=sum(bool(r.get("below_threshold")) for r in rows),
    )
    return out


def below_threshold_note(label: str, entries: list[dict]) -> str | None:
    """A list item where a peer grasped at peaks below its quality threshold (evaluate.peers: where its own
    decoding finds no grasp, it takes its best peaks), counted over its attempts; None where it never did."""
    below = sum(e.get("below_threshold", 0) for e in entries)
    if not below:
        return None
    attempts = sum(e.get("grasp_attempts", e["attempts"]) for e in entries)
    return (f"- {label}: {below} of its {attempts} attempts grasped at a peak below its quality threshold, where "
            "its own decoding finds no grasp.")  # fmt: skip


def kind_entry(rows: list[dict], kind: str) -> dict:
    """The entry of one kind's rows: a retrieval per occluded scene, clutter rounds, else one attempt a scene."""
    return retrieval_entry(rows) if kind == RETRIEVAL else entry(rows, kind == "cluttered")


def summarise(
    trials: list[dict], scenes: list[dict], kinds: list[str], methods: list[str], cameras: list[str]
) -> dict:
    """{kind: {method: the entry of its primary placement (cameras[0], named under "camera") + seconds per
    scene, and the entry of each other placement it ran under that placement's name}}; a method that does not
    run in a kind (cascade-oracle-target outside occluded scenes) is left out of it."""
    groups = grouped(trials)
    out: dict[str, dict] = {}
    for kind in kinds:
        times = [s["seconds"] for s in scenes if s["scene"]["kind"] == kind]
        out[kind] = {}
        for m in methods:
            if times and not all(m in t for t in times):
                continue
            result = kind_entry(groups.get((kind, m, cameras[0]), []), kind)
            result["camera"] = cameras[0]
            result["seconds"] = statistics.fmean(t[m] for t in times) if times else None
            for camera in cameras[1:]:
                if (kind, m, camera) in groups:
                    result[camera] = kind_entry(groups[(kind, m, camera)], kind)
            out[kind][m] = result
    return out


def scene_notes(scenes: list[dict], kinds: list[str]) -> dict:
    """Per kind: scenes run, objects per scene (mean) and, for occluded scenes, how much of the target shows."""
    out = {}
    for kind in kinds:
        rows = [s for s in scenes if s["scene"]["kind"] == kind]
        note = {
            "scenes": len(rows),
            "objects": statistics.fmean(len(s["objects"]) for s in rows) if rows else None,
        }
        visible = [s["visible"] for s in rows if s["visible"] is not None]
        if kind == "occluded":
            note.update(
                visible_median=statistics.median(visible) if visible else None,
                visible_over_80=sum(v > 0.8 for v in visible),
                builder_warnings=sum(bool(s["warning"]) for s in rows),
            )
        note["setup_seconds"] = statistics.fmean(s["seconds"]["setup"] for s in rows) if rows else None
        out[kind] = note
    return out


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def placed(result: dict) -> list[tuple[str, dict]]:
    """(placement, entry): the method's primary placement (the true camera in summaries that do not name it),
    then each other one it ran."""
    primary = result.get("camera", "true")
    return [(primary, result)] + [(c, result[c]) for c in PLACEMENTS if c != primary and c in result]


def _rows(summary: dict, kind: str) -> list[tuple[str, dict, float | None]]:
    """(label, entry, seconds) per method and placement; a secondary placement's label names its camera, and its
    seconds are None (only the primary placement is timed)."""
    rows = []
    for method, result in summary[kind].items():
        for n, (camera, e) in enumerate(placed(result)):
            rows.append(
                (method if n == 0 else f"{method} ({camera} camera)", e, None if n else result["seconds"])
            )
    return rows


def scene_mean(rates: dict[str, float | None]) -> float | None:
    """The mean success rate over the per-scene kinds among `rates` (kind -> rate); None unless two are known."""
    known = [r for k, r in rates.items() if k in PER_SCENE and r is not None and r == r]
    return statistics.fmean(known) if len(known) > 1 else None


def _columns(kinds: list[str]) -> tuple[list[str], list[str]]:
    """The per-scene kinds and the others (clutter), each in the run's order."""
    return [k for k in kinds if k in PER_SCENE], [k for k in kinds if k not in PER_SCENE]


def _counted(e: dict | None) -> str:
    """'90.0% (18/20)'; for a retrieval also ', first attempt 55.0% (11/20)'; '-' where the method did not run."""
    if e is None:
        return "-"
    text = f"{_pct(e['rate'])} ({e['successes']}/{e['attempts']})"
    if "first_attempt" in e:
        text += f", first attempt {_pct(e['first_attempt'])} ({e['first_successes']}/{e['attempts']})"
    return text


def _overview_row(
    label: str, entries: dict[str, dict | None], scene: list[str], rest: list[str], mean: bool
) -> str:
    """One method's row of the overview: per-scene kinds, their mean (when `mean`), clutter."""
    cells = [_counted(entries[k]) for k in scene]
    if mean:
        cells.append(_pct(scene_mean({k: (entries[k] or {}).get("rate") for k in scene})))
    for k in rest:
        e = entries[k]
        cleared = f", {_pct(e['cleared'])} cleared" if e and "cleared" in e else ""
        cells.append(f"{_counted(e)} per attempt{cleared}" if e else "-")
    return f"| {label} | " + " | ".join(cells) + " |"


def method_order(summary: dict) -> list[str]:
    """Every method of any kind, each after the one it follows in its kinds (a method of one kind keeps its
    place among the others)."""
    out: list[str] = []
    for per_kind in summary.values():
        at = 0
        for m in per_kind:
            if m not in out:
                out.insert(at, m)
            at = out.index(m) + 1
    return out


def overview(summary: dict) -> list[str]:
    """Methods by kinds: the per-scene kinds (occluded: retrieved, and the first attempt), their mean, then
    clutter's rate per attempt and share cleared."""
    kinds = list(summary)
    scene, rest = _columns(kinds)
    mean = len(scene) > 1
    head = [*scene, *(["mean of " + ", ".join(scene)] if mean else []), *rest]
    lines = ["| method | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for method in method_order(summary):
        entries = {k: summary[k].get(method) for k in kinds}
        lines.append(_overview_row(method, entries, scene, rest, mean))
        for camera in PLACEMENTS:
            other = {
                k: e.get(camera) if e and e.get("camera", "true") != camera else None
                for k, e in entries.items()
            }
            if any(other.values()) and all(other[k] for k, e in entries.items() if e):
                lines.append(_overview_row(f"{method} ({camera} camera)", other, scene, rest, mean))
    return lines


def _ci(ci: list | None) -> str:
    return f"{_pct(ci[0])}-{_pct(ci[1])}" if ci else "-"


def detail(summary: dict, kind: str) -> list[str]:
    """One kind's table: successes, attempts, rate, interval, cleared (clutter), the first attempt and the
    grasp attempts made (occluded: a retrieval per scene), the failure reasons, seconds per scene."""
    clutter, retrieval = kind == "cluttered", kind == RETRIEVAL
    head = ["method", "retrieved", "scenes", "retrieval rate"] if retrieval else ["method", "successes"]
    head += [] if retrieval else ["attempts", "success rate"]
    head += ["95% CI"] + (["cleared"] if clutter else [])
    head += ["first attempt", "first-attempt 95% CI", "grasp attempts"] if retrieval else []
    head += [*REASON_COLUMNS.values(), "s/scene"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for label, e, seconds in _rows(summary, kind):
        cells = [label, str(e["successes"]), str(e["attempts"]), _pct(e["rate"]), _ci(e["ci"])]
        cells += [_pct(e["cleared"])] if clutter else []
        if retrieval:
            first = f"{_pct(e['first_attempt'])} ({e['first_successes']}/{e['attempts']})"
            cells += [first, _ci(e["first_attempt_ci"]), str(e["grasp_attempts"])]
        cells += [str(e["reasons"][r]) for r in REASON_COLUMNS]
        cells.append("-" if seconds is None else f"{seconds:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown(summary: dict, notes: dict, title: str) -> str:
    lines = [f"# {title}", "", "## Success rate per scene kind (Table III)", "", *overview(summary)]
    for kind in summary:
        n = notes[kind]
        about = f"{n['scenes']} scenes"
        if kind == "cluttered":
            about += f" (clutter-removal rounds, {n['objects'] or 0:.1f} objects each)"
        if kind == RETRIEVAL:
            about += " (each a target retrieval of up to its objects + 1 attempts)"
        if kind == RETRIEVAL and n["visible_median"] is not None:
            about += f", target visible: median {_pct(n['visible_median'])}, {n['visible_over_80']} over 80%"
        lines += ["", f"## {kind}: {about}", "", *detail(summary, kind)]
        notes_below = [below_threshold_note(m, [e]) for m, e in summary[kind].items()]
        lines += [""] + [n for n in notes_below if n] if any(notes_below) else []
    return "\n".join(lines) + "\n"


CSV_COLUMNS = ["kind", "method", "camera", "successes", "attempts", "rate", "ci_low", "ci_high", "cleared",
               "rounds", "objects", "first_attempt", "first_successes", "grasp_attempts", *FAILURES,
               "seconds_per_scene"]  # fmt: skip


def table_csv(summary: dict) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for kind, methods in summary.items():
        for method, result in methods.items():
            for n, (camera, e) in enumerate(placed(result)):
                lo, hi = e["ci"] or (None, None)
                seconds = None if n else result["seconds"]  # only the primary placement is timed
                row = [kind, method, camera, e["successes"], e["attempts"], e["rate"], lo, hi, e.get("cleared"),
                       e.get("rounds"), e.get("objects"), e.get("first_attempt"), e.get("first_successes"),
                       e.get("grasp_attempts"), *(e["reasons"][r] for r in FAILURES), seconds]  # fmt: skip
                writer.writerow(["" if v is None else f"{v:.6g}" if isinstance(v, float) else v for v in row])
    return buffer.getvalue()
