"""Trial records as the paper's Table III: per scene kind and method, successes, attempts, the success rate with
its Wilson 95% interval and the failure reasons; for clutter also the share of placed objects cleared
(VGN's declutter rate). The JSON summary, markdown and CSV tables.

The units differ: single, multiple and occluded scenes are one attempt each (a rate per scene), a clutter round
is many attempts (a rate per attempt, and the share cleared). So the tables average only the per-scene kinds and
give clutter's two figures beside that mean, never inside it.
"""

from __future__ import annotations

import csv
import io
import statistics
from collections import Counter

from evaluate.sim.trials import FAILURES
from evaluate.stats import wilson_interval

PER_SCENE = ("single", "multiple", "occluded")  # kinds of one attempt per scene
REASON_COLUMNS = {
    "nothing_grasped": "missed",
    "slipped": "slipped",
    "collision": "collision",
    "no_grasp_found": "no grasp",
    "wrong_object": "wrong object",
}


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
    }
    if clutter:
        placed = {r["index"]: r["objects"] for r in rows}
        objects = sum(placed.values())
        out.update(cleared=successes / objects if objects else None, rounds=len(placed), objects=objects)
    return out


def summarise(
    trials: list[dict], scenes: list[dict], kinds: list[str], methods: list[str], cameras: list[str]
) -> dict:
    """{kind: {method: entry + seconds per scene, and a "calibrated" entry when it was run}}."""
    groups: dict[tuple, list[dict]] = {}
    for r in trials:
        groups.setdefault((r["kind"], r["method"], r["camera"]), []).append(r)
    out: dict[str, dict] = {}
    for kind in kinds:
        times = [s["seconds"] for s in scenes if s["scene"]["kind"] == kind]
        out[kind] = {}
        for m in methods:
            result = entry(groups.get((kind, m, "true"), []), kind == "cluttered")
            result["seconds"] = statistics.fmean(t[m] for t in times) if times else None
            for camera in cameras[1:]:
                result[camera] = entry(groups.get((kind, m, camera), []), kind == "cluttered")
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


def _placed(result: dict) -> list[tuple[str, dict]]:
    """(placement, entry): the true camera's, and the calibrated one's when it was run."""
    return [("true", result)] + ([("calibrated", result["calibrated"])] if "calibrated" in result else [])


def _rows(summary: dict, kind: str) -> list[tuple[str, dict, float | None]]:
    """(label, entry, seconds) per method and placement."""
    rows = []
    for method, result in summary[kind].items():
        for camera, e in _placed(result):
            rows.append((method if camera == "true" else f"{method} ({camera})", e, result["seconds"]))
    return rows


def scene_mean(rates: dict[str, float | None]) -> float | None:
    """The mean success rate over the per-scene kinds among `rates` (kind -> rate); None unless two are known."""
    known = [r for k, r in rates.items() if k in PER_SCENE and r is not None and r == r]
    return statistics.fmean(known) if len(known) > 1 else None


def _columns(kinds: list[str]) -> tuple[list[str], list[str]]:
    """The per-scene kinds and the others (clutter), each in the run's order."""
    return [k for k in kinds if k in PER_SCENE], [k for k in kinds if k not in PER_SCENE]


def _counted(e: dict) -> str:
    """'90.0% (18/20)'."""
    return f"{_pct(e['rate'])} ({e['successes']}/{e['attempts']})"


def _overview_row(label: str, entries: dict[str, dict], scene: list[str], rest: list[str], mean: bool) -> str:
    """One method's row of the overview: per-scene kinds, their mean (when `mean`), clutter."""
    cells = [_counted(entries[k]) for k in scene]
    if mean:
        cells.append(_pct(scene_mean({k: entries[k]["rate"] for k in scene})))
    for k in rest:
        e = entries[k]
        cleared = f", {_pct(e['cleared'])} cleared" if "cleared" in e else ""
        cells.append(f"{_counted(e)} per attempt{cleared}")
    return f"| {label} | " + " | ".join(cells) + " |"


def overview(summary: dict) -> list[str]:
    """Methods by kinds: the per-scene kinds, their mean, then clutter's rate per attempt and share cleared."""
    kinds = list(summary)
    methods = list(summary[kinds[0]]) if kinds else []
    scene, rest = _columns(kinds)
    mean = len(scene) > 1
    head = [*scene, *(["mean of " + ", ".join(scene)] if mean else []), *rest]
    lines = ["| method | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for method in methods:
        lines.append(_overview_row(method, {k: summary[k][method] for k in kinds}, scene, rest, mean))
        cal = {k: summary[k][method].get("calibrated") for k in kinds}
        if all(cal.values()):
            lines.append(_overview_row(f"{method} (calibrated)", cal, scene, rest, mean))
    return lines


def detail(summary: dict, kind: str) -> list[str]:
    clutter = kind == "cluttered"
    head = ["method", "successes", "attempts", "success rate", "95% CI"] + (["cleared"] if clutter else [])
    head += [*REASON_COLUMNS.values(), "s/scene"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for label, e, seconds in _rows(summary, kind):
        ci = f"{_pct(e['ci'][0])}-{_pct(e['ci'][1])}" if e["ci"] else "-"
        cells = [label, str(e["successes"]), str(e["attempts"]), _pct(e["rate"]), ci]
        cells += [_pct(e["cleared"])] if clutter else []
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
        if kind == "occluded" and n["visible_median"] is not None:
            about += f", target visible: median {_pct(n['visible_median'])}, {n['visible_over_80']} over 80%"
        lines += ["", f"## {kind}: {about}", "", *detail(summary, kind)]
    return "\n".join(lines) + "\n"


CSV_COLUMNS = ["kind", "method", "camera", "successes", "attempts", "rate", "ci_low", "ci_high", "cleared",
               "rounds", "objects", *FAILURES, "seconds_per_scene"]  # fmt: skip


def table_csv(summary: dict) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for kind, methods in summary.items():
        for method, result in methods.items():
            for camera, e in _placed(result):
                lo, hi = e["ci"] or (None, None)
                row = [kind, method, camera, e["successes"], e["attempts"], e["rate"], lo, hi, e.get("cleared"),
                       e.get("rounds"), e.get("objects"), *(e["reasons"][r] for r in FAILURES), result["seconds"]]  # fmt: skip
                writer.writerow(["" if v is None else f"{v:.6g}" if isinstance(v, float) else v for v in row])
    return buffer.getvalue()
