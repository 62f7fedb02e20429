"""Crossval runs: per data file, each method's test-fold accuracy as mean +- std over the folds with the fold
values and the pooled hits (Wilson 95% CI), the baselines labelled as such; a bar chart of the same; and, on
real images, a spread of the cascade's samples over every fold."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from evaluate.crossval import LIKELIEST as LIKELIEST_ROW
from evaluate.crossval import ORACLE as ORACLE_ROW
from evaluate.crossval import warned_runs
from evaluate.report import fmt, plot, real
from evaluate.report.options import Options
from evaluate.report.runs import CrossvalRun
from graspdata.format import GraspFile

PROTOCOL = "val_fold=false keep_best=false"  # what evaluate.crossval sets on every fold's training run
TRAINED, COMPARED, BASELINE, ORACLE, LIKELIEST = (
    "trained per fold",
    "compared bundle (not trained here)",
    "baseline (no training)",
    "analysis: the same bundle given the true masks",
    "analysis: the same bundle keeping its likeliest detection",
)
ANALYSES = {
    f" {ORACLE_ROW}": ORACLE,
    f" {LIKELIEST_ROW}": LIKELIEST,
}  # crossval's rows of a cascade run another way


def role(run: CrossvalRun, method: str) -> str:
    """Whether a method was trained on each fold, is a bundle given for comparison, an analysis of one of those
    run another way (the oracle detector, the likeliest detection kept), or a baseline."""
    if method in run.summary.get("nets", []):
        return TRAINED
    if method in run.summary.get("compare", {}):
        return COMPARED
    return next((kind for suffix, kind in ANALYSES.items() if method.endswith(suffix)), BASELINE)


def _colour(run: CrossvalRun, method: str) -> str:
    """The cascade blue, the trained peers red, compared bundles orange, the baselines grey, the analyses green
    (oracle) and purple (likeliest detection)."""
    if method == "cascade":
        return "C0"
    return {TRAINED: "C3", COMPARED: "C1", BASELINE: "grey", ORACLE: "C2", LIKELIEST: "C4"}[role(run, method)]


def by_data(run: CrossvalRun) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for m in run.methods:
        out.setdefault(str(m["data"]), []).append(m)
    return out


def mean_std(m: dict[str, Any]) -> str:
    """'45.0% +- 7.1' (the std in percentage points; '-' from a single fold)."""
    std = "-" if fmt.missing(m.get("std")) else f"{100 * float(m['std']):.1f}"
    return f"{fmt.pct(m.get('mean'))} ± {std}"


def pooled(m: dict[str, Any]) -> str:
    """'pooled 45.2% [40.1-50.3%] (90/199)': the folds' samples together."""
    share = m["correct"] / m["scored"] if m["scored"] else None
    return "pooled " + fmt.rate(share, m.get("ci"), m["correct"], m["scored"])


def _fold_configs(run: CrossvalRun) -> dict[str, dict[str, Any]]:
    """fold{i}/runs/<net> -> the config its config.yaml records, for every fold run at hand."""
    out = {}
    for path in sorted(run.path.glob("fold*/runs/*/config.yaml")):
        try:
            record = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError):
            continue
        if isinstance(record, dict) and isinstance(record.get("config"), dict):
            out[str(path.parent.relative_to(run.path))] = record["config"]
    return out


def checked(run: CrossvalRun) -> str:
    """Whether the fold runs' own configs confirm that nothing chose a checkpoint."""
    configs = _fold_configs(run)
    if not configs:
        return "(The fold training runs are not at hand to confirm it.)"
    chose = [name for name, c in configs.items() if c.get("val_fold", True) or c.get("keep_best", True)]
    if chose:
        return f"But the configs of {', '.join(chose)} do not say {PROTOCOL}: a held-out set chose their weights."
    return f"The config.yaml of all {len(configs)} fold training runs confirms it."


def protocol(run: CrossvalRun) -> str:
    """What the table's numbers are, and how the folds were trained."""
    k = len(run.folds)
    return (
        f"Test-fold figures of a {k}-fold cross-validation ({run.summary['split']}, preset "
        f"{run.summary.get('preset', '?')}) in which nothing chose a checkpoint: each fold's networks trained "
        f"on the other folds with `{PROTOCOL}` and their last weights were scored on the fold itself, so "
        "every sample is scored once, by the fold that holds it. Mean ± std (percentage points, sample std) "
        "over the folds' accuracies; the pooled hits add the folds' samples, with their Wilson 95% interval; "
        f"rectangle metric, exact IoU > 0.25, 30 deg, top-1. {checked(run)}{selection_note(run)}"
        + warned_note(run)
    )


def warned_note(run: CrossvalRun) -> str:
    """The fold runs that ended with a warning (train.engine: a collapsed peer), whose rows measure what it says."""
    warned = [f"{fold} {net}" for fold, net, _ in warned_runs(run.summary)]
    if not warned:
        return ""
    said = "These fold runs ended with a warning, and their rows measure what it says (crossval.md)"
    return f" {said}: {', '.join(warned)}."


def selection_note(run: CrossvalRun) -> str:
    """Which folds chose settings: their figures are selection figures, outside the mean and the pooled hits."""
    chosen = run.summary.get("selection_folds") or []
    if not chosen:
        return ""
    folds = ", ".join(f"fold{k}" for k in chosen)
    return (
        f" Settings were chosen looking at {folds}: its figures are selection figures, shown in their own "
        "column and left out of the mean, the std and the pooled hits."
    )


def _lead(rows: list[dict[str, Any]], run: CrossvalRun) -> dict[str, Any]:
    """The row the headline leads with: the cascade, else the first trained method, else the first."""
    trained = [m for m in rows if role(run, m["method"]) == TRAINED]
    return next((m for m in rows if m["method"] == "cascade"), trained[0] if trained else rows[0])


def headline(runs: list[CrossvalRun]) -> list[str]:
    lines = []
    for run in runs:
        for data, rows in by_data(run).items():
            lead = _lead(rows, run)
            text = (
                f"Cross-validation ({data}, {run.summary['split']}, {len(run.folds)} test folds, nothing chose a "
                f"checkpoint): {lead['method']} {mean_std(lead)} over the folds ({pooled(lead)})"
            )
            others = [m for m in rows if m is not lead]
            bases = [f"{m['method']} {mean_std(m)}" for m in others if role(run, m["method"]) == BASELINE]
            rest = [f"{m['method']} {mean_std(m)}" for m in others if role(run, m["method"]) != BASELINE]
            if bases:
                text += " against the baselines " + ", ".join(bases)
            lines.append(text + "".join(f"; {r}" for r in rest))
    return lines


def _table(run: CrossvalRun, rows: list[dict[str, Any]]) -> list[str]:
    head = [
        "method",
        "what",
        "mean ± std",
        "per fold",
        "pooled hits",
        "pooled 95% CI (Wilson)",
        "selection folds",
    ]
    body = [
        [
            m["method"],
            role(run, m["method"]),
            mean_std(m),
            " / ".join(fmt.pct(a) for a in m["folds"]) or "-",
            f"{m['correct']} / {m['scored']}",
            fmt.interval(m.get("ci")),
            " / ".join(f"fold{k}: {fmt.pct(a)}" for k, a in (m.get("selection") or {}).items()) or "-",
        ]
        for m in rows
    ]
    return fmt.table(head, body)


def _tick(run: CrossvalRun, method: str) -> str:
    return f"{method} (baseline)" if role(run, method) == BASELINE else method


def chart(run: CrossvalRun):
    """One panel per data file: per method the mean accuracy over the folds, the std as error bars, the fold
    values as dots."""
    groups = by_data(run)
    fig, axes = plot.new(7, 0.4 * max(len(r) for r in groups.values()) + 1.3, len(groups), 1)
    for (data, rows), (ax,) in zip(groups.items(), axes, strict=True):
        y = np.arange(len(rows))[::-1]
        mean = np.array([100 * float(np.nan_to_num(m["mean"])) for m in rows])
        std = np.array([100 * float(np.nan_to_num(m["std"])) for m in rows])
        ax.barh(y, mean, xerr=std, capsize=3, color=[_colour(run, m["method"]) for m in rows], alpha=0.85)
        for yk, m in zip(y, rows, strict=True):
            folds = 100 * np.asarray(m["folds"], float)
            label = "a fold" if yk == y[0] else None
            ax.scatter(folds, np.full(len(folds), yk), s=14, c="black", zorder=3, label=label)
        ax.set_yticks(y, [_tick(run, m["method"]) for m in rows], fontsize=7)
        ax.set(
            xlim=(0, 100),
            xlabel="test-fold accuracy % (rectangle metric): mean, std bars, folds as dots",
            title=f"{run.name}: {data} ({run.summary['split']})",
        )
        ax.grid(alpha=0.3, axis="x")
        ax.legend(fontsize=7, loc="lower right")
    return fig


def data_files(run: CrossvalRun) -> dict[str, Path]:
    """Data stem -> the data file at hand."""
    paths = [Path(p) for p in run.summary.get("data", [])]
    return {p.stem: p for p in paths if p.is_file()}


def _real(run: CrossvalRun, stem: str, path: Path, figures: plot.Figures, options: Options) -> list[str]:
    """The spread of the cascade's samples over every fold, on a data file of real images."""
    with GraspFile(path) as data:
        if not real.is_real(data):
            return []
        runs = [
            real.scored(pred, f"fold {i}", run.path / f"fold{i}" / "bundles" / "cascade")
            for i in run.folds
            if (pred := run.path / f"fold{i}" / "eval" / stem / "cascade" / "predictions.h5").is_file()
        ]
        what = f"{run.name}, the cascade of each fold on its test fold of {path.name}"
        return ["", *real.section(data, runs, figures, f"crossval-{run.name}-{stem}-real", what, options)]


def section(runs: list[CrossvalRun], figures: plot.Figures, options: Options) -> list[str]:
    lines = ["## Cross-validation"]
    for run in runs:
        lines += ["", f"### {run.name}", "", protocol(run)]
        for data, rows in by_data(run).items():
            lines += ["", f"**{data}**", "", *_table(run, rows)]
        path = figures.save(chart(run), f"crossval-{run.name}")
        lines += ["", fmt.figure(path, f"cross-validation accuracies, {run.name}")]
        if "cascade" in run.summary.get("nets", []):
            for stem, data in data_files(run).items():
                lines += _real(run, stem, data, figures, options)
    return lines


def provenance(runs: list[CrossvalRun]) -> list[str]:
    out = []
    for run in runs:
        s = run.summary
        compare = ", ".join(f"{k} = {v}" for k, v in s.get("compare", {}).items()) or "none"
        init = ", ".join(f"{k} = {v}" for k, v in s.get("init", {}).items()) or "none"
        out.append(
            f"- crossval run {run.name}: split {s['split']} ({len(run.folds)} folds), preset {s.get('preset')}, "
            f"trained {', '.join(s.get('nets', [])) or '-'} per fold ({PROTOCOL}); data "
            f"{', '.join(s.get('data', []))}; extra training data {', '.join(s.get('extra_data', [])) or 'none'}; "
            f"init {init}; compared bundles {compare}"
        )
    return out
