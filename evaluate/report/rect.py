"""Rect runs: the rectangle metric next to the mask baselines on the same samples, the best and worst samples
drawn (with Q-Net's heat maps for a cascade; on real images a spread of samples instead, report.real) and
Y-Net's error per angle bin."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evaluate.cascade import Cascade
from evaluate.predictions import read_predictions
from evaluate.report import fmt, maskbase, picks, plot, real, ynetbins
from evaluate.report.options import Options
from evaluate.report.qmaps import cascade_options
from evaluate.report.runs import RectRun
from evaluate.report.samples import grasp_figure
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from train.bundle import Bundle

ABOUT = (
    "A prediction is correct when a positive ground-truth rectangle lies within 30 deg of it (modulo 180) "
    "and overlaps it with IoU > 0.25; a sample is a hit when one of its first K predictions is correct. The "
    "mask baselines read the true instance masks; the report computes them on the same samples, scored by "
    "the same code."
)
FIGURES = (
    "Predicted grasps (top-1 red and bold, the next ones orange; each rectangle with its closing axis, the "
    "line from finger to finger) over the RGB, the positive ground truth (green) and, for a cascade, Q-Net's "
    "quality maps in the objects' crops with the chosen points (x), from the bundle re-run with the "
    "predictions' options. Samples are ranked by top-1 correctness, then IoU with the best positive; ties "
    "by sample id."
)


def model_name(run: RectRun) -> str:
    return str(run.attrs.get("model_name") or Path(str(run.attrs.get("model", "model"))).name)


def data_file(run: RectRun) -> Path | None:
    path = Path(str(run.score.get("data") or run.attrs.get("data", "")))
    return path if path.is_file() else None


def bundle_of(run: RectRun) -> Bundle | None:
    """The predictions' bundle, when it is still where the predictions say."""
    model = str(run.attrs.get("model") or "")
    try:
        return Bundle(model) if model else None
    except GraspDataError:
        return None


def baselines(run: RectRun, progress: bool = False) -> dict[str, dict]:
    path, s = data_file(run), run.score
    if path is None:
        return {}
    return maskbase.baselines(path, s.get("split"), s.get("iou", "exact"), int(s.get("top", 1)), progress)


def what(run: RectRun) -> str:
    s = run.score
    data = Path(str(s.get("data", "?"))).name
    return f"{data}, {s.get('split') or 'all samples'}, {s.get('iou', 'exact')} IoU, top-{s.get('top', 1)}"


def headline(runs: list[RectRun]) -> list[str]:
    lines = []
    for run in runs:
        s = run.score
        text = f"Rectangle metric ({what(run)}): {model_name(run)} "
        text += f"{fmt.rate(s['accuracy'], s.get('ci'), s.get('correct'), s.get('scored'))}"
        bases = [f"{maskbase.NAMES[k]} {fmt.rate(b['accuracy'], b['ci'])}" for k, b in baselines(run).items()]
        if bases:
            lines.append(text + " against " + ", ".join(bases) + " on the same samples")
        else:
            lines.append(text + " (no mask baseline: the data file has no instance masks or is not at hand)")
    return lines


def _row(name: str, s: dict) -> list[str]:
    return [name, f"{s['correct']} / {s['scored']}", fmt.pct(s["accuracy"]), fmt.interval(s.get("ci"))]


def _table(run: RectRun, progress: bool) -> list[str]:
    s = run.score
    head = ["method", "correct / scored", "accuracy", "95% CI (Wilson)"]
    rows = [_row(model_name(run), s)]
    rows += [_row(f"{maskbase.NAMES[k]} (same samples)", b) for k, b in baselines(run, progress).items()]
    lines = fmt.table(head, rows)
    if len(s.get("per_source", {})) > 1:
        per = [_row(src, g) for src, g in s["per_source"].items()]
        lines += ["", f"{model_name(run)} per source:", "", *fmt.table(["source", *head[1:]], per)]
    notes = [
        f"{s[k]} {text}"
        for k, text in (
            ("without_positive", "samples without a positive rectangle (not scored)"),
            ("missing", "scored samples without predictions (misses)"),
        )
        if s.get(k)
    ]
    return lines + (["", "; ".join(notes) + "."] if notes else [])


def _samples(run: RectRun, data: GraspFile, figures: plot.Figures, options: Options, bundle) -> list[str]:
    pred = read_predictions(run.predictions)
    indices = maskbase.scored_indices(data, run.score.get("split"))
    best, worst = picks.pick(
        picks.outcomes(pred, data, indices, run.score.get("iou", "exact")), options.samples
    )
    cascade = None
    if bundle is not None and bundle.kind == "cascade":
        cascade = Cascade(bundle, options.device, cascade_options(run.attrs.get("options")))
    lines = [FIGURES]
    for title, chosen in (("best", best), ("worst", worst)):
        if chosen:
            fig = grasp_figure(picks.panels(pred, data, chosen, cascade))
            path = figures.save(fig, f"rect-{run.name}-{title}")
            lines += ["", f"The {len(chosen)} {title} samples:", "", fmt.figure(path, f"{title} samples")]
    return lines


def _errors(name: str, err: np.ndarray) -> list[str]:
    if not len(err):
        return [name, "-", "-", "-", "0"]
    within = [fmt.pct(np.mean(err <= d)) for d in (15, 30)]
    return [name, f"{err.mean():.1f}", *within, str(len(err))]


def _ynet(
    run: RectRun, data: GraspFile, figures: plot.Figures, options: Options, bundle: Bundle
) -> list[str]:
    indices = maskbase.scored_indices(data, run.score.get("split"))
    result = ynetbins.measure(bundle, data, indices, options.ynet_grasps, options.device, options.progress)
    if result is None:
        return []
    path = figures.save(ynetbins.figure(result), f"rect-{run.name}-ynet-bins")
    head = ["angle from", "mean error (deg)", "within 15 deg", "within 30 deg", "crops"]
    rows = [
        _errors("Y-Net", result.errors),
        _errors("mask rectangle's angle", result.mask_errors),
        [
            "random guess (expected)",
            f"{ynetbins.RANDOM_ERROR:.1f}",
            fmt.pct(31 / 180),
            fmt.pct(61 / 180),
            "-",
        ],
    ]
    about = (
        f"Y-Net on crops of {result.grasps} positive grasps of the scored samples, each turned by "
        f"{len(ynetbins.ROTATIONS)} angles (0, 10, ..., 170 deg), cut by the training rule; errors modulo "
        "180:"
    )
    return ["", about, "", *fmt.table(head, rows), "", fmt.figure(path, "Y-Net error per angle bin")]


def _real(run: RectRun, data: GraspFile, figures: plot.Figures, options: Options, bundle) -> list[str]:
    """The spread of real samples, the worst among them, as the run's own predictions scored them."""
    s = run.score
    scored = real.Scored(read_predictions(run.predictions), bundle, s.get("split"), s.get("iou", "exact"))
    return real.section(data, [scored], figures, f"rect-{run.name}-real", model_name(run), options)


def _figures(run: RectRun, figures: plot.Figures, options: Options) -> list[str]:
    path = data_file(run)
    if path is None:
        return [f"(The data file {run.score.get('data')} is not at hand: no sample figures.)"]
    bundle = bundle_of(run)
    with GraspFile(path) as data:
        if real.is_real(data):
            lines = _real(run, data, figures, options, bundle)
        else:
            lines = _samples(run, data, figures, options, bundle)
        if bundle is None:
            lines += [
                "",
                f"(The bundle {run.attrs.get('model')} is not at hand: no heat maps, no Y-Net errors.)",
            ]
        elif bundle.kind == "cascade":
            lines += _ynet(run, data, figures, options, bundle)
    return lines


def section(runs: list[RectRun], figures: plot.Figures, options: Options) -> list[str]:
    lines = ["## Rectangle metric", "", ABOUT]
    for run in runs:
        lines += ["", f"### {run.name}: {model_name(run)} ({what(run)})", "", *_table(run, options.progress)]
        lines += ["", *_figures(run, figures, options)]
    return lines


def provenance(runs: list[RectRun]) -> list[str]:
    out = []
    for run in runs:
        s, opts = run.score, run.attrs.get("options")
        opts = ", ".join(f"{k}={v}" for k, v in opts.items()) if isinstance(opts, dict) else str(opts or "-")
        out.append(
            f"- rect run {run.name}: model {run.attrs.get('model')} ({opts}); data {s.get('data')}, split "
            f"{s.get('split') or 'all'} (from {s.get('split_from') or '-'}), {s.get('samples')} samples; "
            f"predictions made {run.attrs.get('created', '?')}"
        )
    return out
