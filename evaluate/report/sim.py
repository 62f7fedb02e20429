"""Sim runs: success rates per scene kind in the layout of the paper's Table III (methods by kinds, rate with
its 95% interval), a grouped bar chart, and the failure reasons."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from evaluate.report import fmt, plot
from evaluate.report.runs import SimRun
from evaluate.sim import paired
from evaluate.sim.report import (
    PER_SCENE,
    PLACEMENTS,
    below_threshold_note,
    method_order,
    scene_mean,
    seed_note,
)

METHODS = {
    "cascade": "cascade",
    "cascade-oracle-target": "cascade, target given by its true mask (oracle selection)",
    "centre": "rectangle centre + detected angle (no Q-Net)",
    "unchecked": "cascade, first candidate only (no finger check)",
    "random": "random grasp on the true mask",
    "heuristic": "mask heuristic on the true mask",
    "heuristic-checked": "mask heuristic on the true mask, 24 candidates + finger check (the cascade's treatment)",
    "oracle": "upper bound: best simulation-verified label",
}
REASONS = {
    "nothing_grasped": "missed",
    "slipped": "slipped",
    "collision": "collision",
    "no_grasp_found": "no grasp found",
    "wrong_object": "wrong object",
}


def label(method: str) -> str:
    return METHODS.get(method, f"{method} (peer)")


def kinds(run: SimRun) -> list[str]:
    return list(run.results)


def methods(run: SimRun) -> list[str]:
    """Every method of any kind, in the order the run lists them."""
    return method_order(run.results)


def _entry(run: SimRun, kind: str, method: str) -> dict | None:
    return run.results.get(kind, {}).get(method)


def _split(run: SimRun) -> tuple[list[str], list[str]]:
    """The run's per-scene kinds (single, multiple, occluded) and the others (clutter), in its order."""
    return [k for k in kinds(run) if k in PER_SCENE], [k for k in kinds(run) if k not in PER_SCENE]


def _mean(run: SimRun, method: str) -> str:
    """' (mean 87.5%)' over the per-scene kinds, '' unless two are known."""
    scene, _ = _split(run)
    mean = scene_mean({k: (_entry(run, k, method) or {}).get("rate") for k in scene})
    return "" if mean is None else f" (mean {fmt.pct(mean)})"


def _clutter(run: SimRun, method: str, rate: Callable[[dict], str], sep: str) -> str:
    """'{sep}cluttered 70% per attempt (55.0% cleared)' for each kind of many attempts a scene."""
    out = ""
    for kind in _split(run)[1]:
        e = _entry(run, kind, method)
        if e is not None:
            cleared = f" ({fmt.pct(e['cleared'])} cleared)" if e.get("cleared") is not None else ""
            out += f"{sep}{kind} {rate(e)} per attempt{cleared}"
    return out


def _first(e: dict, text: Callable[[dict], str]) -> str:
    """' (first attempt 55.0%)' for a retrieval's entry (`text` formats its first-attempt rate), '' otherwise."""
    return f" (first attempt {text(e)})" if "first_attempt" in e else ""


def _first_rate(e: dict) -> str:
    """A retrieval's first-attempt rate with its interval: '55.0% [34.2-74.2%]'."""
    return fmt.rate(e["first_attempt"], e.get("first_attempt_ci"))


def with_intervals(run: SimRun, method: str) -> str:
    """'90.0% [81.3-94.9%], 85.0% [...], 80.0% [...] (first attempt 55.0% [...]) (mean 85.0%); cluttered 70.0%
    [...] per attempt (55.0% cleared)'."""
    scene, _ = _split(run)
    entries = [e for k in scene if (e := _entry(run, k, method)) is not None]
    cells = ", ".join(fmt.rate(e["rate"], e.get("ci")) + _first(e, _first_rate) for e in entries)
    tail = _clutter(run, method, lambda e: fmt.rate(e["rate"], e.get("ci")), "; ")
    return (cells + _mean(run, method) + tail).removeprefix("; ")


def _whole(value: float | None) -> str:
    """'56' (a rate in whole percent); '-' when missing."""
    return "-" if fmt.missing(value) else f"{100 * value:.0f}"


def plain(run: SimRun, method: str) -> str:
    """'88 / 89 / 76 (first attempt 56)% (mean 84.3%), cluttered 35% per attempt (30.0% cleared)'."""
    entries = [_entry(run, k, method) or {} for k in _split(run)[0]]
    values = [_whole(e.get("rate")) + _first(e, lambda e: _whole(e["first_attempt"])) for e in entries]
    cells = " / ".join(values) + "%" if values else ""
    tail = _clutter(run, method, lambda e: "-" if fmt.missing(e["rate"]) else f"{100 * e['rate']:.0f}%", ", ")
    return (cells + _mean(run, method) + tail).removeprefix(", ")


def headline(runs: list[SimRun]) -> list[str]:
    lines = []
    for run in runs:
        names = methods(run)
        main = next((m for m in names if m == "cascade"), names[0])
        scene, rest = _split(run)
        listed = " / ".join(scene) + "".join(f"; {k}" for k in rest)
        text = f"Success in simulation ({_scenes(run)}; {listed}): {label(main)} "
        text += with_intervals(run, main)
        others = [f"{label(m)} {plain(run, m)}" for m in names if m != main]
        lines.append(text + (f"; same scenes: {'; '.join(others)}" if others else ""))
    return lines


def _scenes(run: SimRun) -> str:
    counts = {n.get("scenes") for n in run.notes.values() if isinstance(n, dict)}
    scenes = f"{counts.pop()} scenes per kind" if len(counts) == 1 else "scenes per kind as listed"
    seed = run.settings.get("seed")
    placed = ", grasps placed by the calibrated camera" if primary_camera(run) == "calibrated" else ""
    return (
        scenes + (f", seed {seed}{seed_note(seed)}" if seed is not None else "") + ", test objects" + placed
    )


def _table3_cells(run: SimRun, entries: dict[str, dict | None]) -> list[str]:
    """Per-scene kinds (rate, interval, successes/attempts), their mean, then clutter per attempt and cleared."""
    scene, rest = _split(run)
    cells = [
        "-" if (e := entries[k]) is None else fmt.rate(e["rate"], e.get("ci"), e["successes"], e["attempts"])
        for k in scene
    ]
    for n, k in enumerate(scene):
        if (e := entries[k]) is not None and "first_attempt" in e:
            first = fmt.rate(
                e["first_attempt"], e.get("first_attempt_ci"), e["first_successes"], e["attempts"]
            )
            cells[n] = f"retrieved {cells[n]}; first attempt {first}"
    if len(scene) > 1:
        cells.append(fmt.pct(scene_mean({k: (entries[k] or {}).get("rate") for k in scene})))
    for k in rest:
        e = entries[k]
        cell = "-" if e is None else fmt.rate(e["rate"], e.get("ci"), e["successes"], e["attempts"])
        if e is not None and e.get("cleared") is not None:
            cell += f", {fmt.pct(e['cleared'])} cleared"
        cells.append(cell)
    return cells


def table3(run: SimRun) -> list[str]:
    """Methods by kinds; the mean is over the per-scene kinds only, clutter (per attempt) stands beside it."""
    scene, rest = _split(run)
    mean = [f"mean of {', '.join(scene)}"] if len(scene) > 1 else []
    head = ["method", *scene, *mean, *(f"{k} (per attempt)" for k in rest)]
    rows = []
    for m in methods(run):
        for camera in ("", *PLACEMENTS):
            entries = {}
            for kind in kinds(run):
                e = _entry(run, kind, m)
                entries[kind] = e if e is None or not camera else _secondary(e, camera)
            if any(e is not None for e in entries.values()):
                name = label(m) + (f" ({camera} camera)" if camera else "")
                rows.append([name, *_table3_cells(run, entries)])
    return fmt.table(head, rows)


def _secondary(e: dict, camera: str) -> dict | None:
    """A method's entry under a placement other than its primary one (None if it did not run under it)."""
    return e.get(camera) if e.get("camera", "true") != camera else None


def _placement_note(run: SimRun) -> str:
    """How the run placed its grasps, for its table's caption."""
    if primary_camera(run) == "calibrated":
        return (
            "; every grasp placed by the hand-eye calibrated camera (grasp-eval calibrate), as a robot would, and "
            "for the rows marked (true camera) also by the true pose"
        )
    return "; grasps placed by the true camera" + (
        " (rows marked (calibrated camera): by the calibrated one)" if run.settings.get("calibration") else ""
    )


def primary_camera(run: SimRun) -> str:
    """The camera that placed the run's grasps first (the true one in summaries that do not name it)."""
    entries = [e for per_kind in run.results.values() for e in per_kind.values()]
    return entries[0].get("camera", "true") if entries else "true"


def reasons(run: SimRun) -> list[str]:
    """Failure reasons per method, summed over the scene kinds."""
    head = ["method", "attempts", "successes", *REASONS.values()]
    rows = []
    for m in methods(run):
        entries = [e for k in kinds(run) if (e := _entry(run, k, m)) is not None]
        total = {r: sum(e.get("reasons", {}).get(r, 0) for e in entries) for r in REASONS}
        rows.append(
            [
                label(m),
                sum(e["attempts"] for e in entries),
                sum(e["successes"] for e in entries),
                *total.values(),
            ]
        )
    return fmt.table(head, rows)


def _bars(entries: list[dict | None]) -> tuple[np.ndarray, np.ndarray]:
    """Rates (%) and their (2, K) error bars down to and up to the interval; 0 where nothing is known."""
    rate = np.array([100 * e["rate"] if e and e.get("rate") is not None else 0.0 for e in entries])
    ci = 100 * np.array([(e or {}).get("ci") or [np.nan, np.nan] for e in entries], np.float64).reshape(-1, 2)
    err = np.nan_to_num(np.abs(ci - rate[:, None]).T)
    return rate, err


def chart(run: SimRun):
    """Bars per kind, one per method, with the Wilson 95% intervals."""
    ks, ms = kinds(run), methods(run)
    fig, ((ax,),) = plot.new(7.5, 3.4)
    width = 0.8 / max(len(ms), 1)
    x = np.arange(len(ks))
    for n, m in enumerate(ms):
        rate, err = _bars([_entry(run, k, m) for k in ks])
        ax.bar(x + (n - (len(ms) - 1) / 2) * width, rate, width * 0.95, label=label(m), yerr=err, capsize=2)
    ax.set_xticks(x, ks)
    ax.set(
        ylim=(0, 105),
        ylabel="success rate %, 95% CI",
        title=f"{run.name}: simulated grasping trials ({primary_camera(run)} camera)",
    )
    fig.legend(fontsize=7, ncols=3, loc="outside lower center")
    ax.grid(alpha=0.3, axis="y")
    return fig


def section(runs: list[SimRun], figures: plot.Figures) -> list[str]:
    lines = [
        "## Simulated grasping trials",
        "",
        "Grasps executed by the simulated gripper in PyBullet scenes of test objects: one attempt per scene "
        "(single, multiple), target retrieval (occluded: the clicked target lifted within the objects in the "
        "scene plus one attempts, with the first attempt's rate beside it) or clutter-removal rounds "
        "(cluttered; cleared = share of the placed objects removed). Every method ran on the same scenes in "
        "the same run.",
    ]

    for run in runs:
        path = figures.save(chart(run), f"sim-{run.name}")
        lines += [
            "",
            f"### {run.name} ({_scenes(run)})",
            "",
            "Success rate per scene kind, the paper's Table III (rate, Wilson 95% CI, successes/attempts; the "
            "mean is over the kinds of one attempt per scene, clutter's rate is per attempt and stands beside "
            "it)" + _placement_note(run) + ":",
            "",
            *table3(run),
            *_paired(run),
            "",
            fmt.figure(path, f"success rates, {run.name}"),
            "",
            "Failure reasons (attempts summed over the scene kinds):",
            "",
            *reasons(run),
        ]
        below = [
            below_threshold_note(label(m), [e for k in kinds(run) if (e := _entry(run, k, m))])
            for m in methods(run)
        ]
        lines += ["", *(n for n in below if n)] if any(below) else []
        occluded = run.notes.get("occluded", {})
        if occluded.get("visible_median") is not None:
            lines += [
                "",
                f"Occluded targets: median {fmt.pct(occluded['visible_median'])} of the silhouette visible, "
                f"{occluded.get('visible_over_80')} over 80%.",
            ]
    return lines


def _paired(run: SimRun) -> list[str]:
    """The methods paired against the reference on the same scenes (none in summaries written before it)."""
    rows = paired.table(run.paired, label) if run.paired else []
    if not rows:
        return []
    return ["", f"Paired against {label(run.paired['reference'])} on the same scenes. " + paired.explained(run.paired),
            "", *rows]  # fmt: skip


def provenance(runs: list[SimRun]) -> list[str]:
    out = []
    for run in runs:
        s = run.settings
        models = ", ".join(p for p in [s.get("model"), *(s.get("peers") or [])] if p) or "-"
        objects = ", ".join(
            f"{k} {n['objects']:.1f}" for k, n in run.notes.items() if n.get("objects") is not None
        )
        out.append(
            f"- sim run {run.name}: {_scenes(run)}; models {models}; renderer {s.get('renderer', '?')}, "
            f"device {s.get('device', '?')}; objects per scene: {objects or '?'}"
        )
    return out
