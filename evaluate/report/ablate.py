"""Ablate runs: the rectangle metric of the cascade's variants, the peers and the mask baselines on the same
samples, as a table and a bar chart with the 95% intervals, per data file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from evaluate.ablate import VARIANTS
from evaluate.report import fmt, plot, real
from evaluate.report.options import Options
from evaluate.report.runs import AblateRun
from graspdata.format import GraspFile


def is_baseline(method: str) -> bool:
    return "(true masks)" in method


def _colour(method: str) -> str:
    """The cascade blue, its variants orange, the mask baselines grey, the peers red."""
    if method == "cascade":
        return "C0"
    if method in VARIANTS:
        return "C1"
    return "grey" if is_baseline(method) else "C3"


def by_data(run: AblateRun) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for row in run.rows:
        out.setdefault(str(row.get("data", "")), []).append(row)
    return out


def _ci(row: dict) -> list[float | None]:
    return [row.get("ci_low"), row.get("ci_high")]


def headline(runs: list[AblateRun]) -> list[str]:
    lines = []
    for run in runs:
        for data, rows in by_data(run).items():
            first, *rest = rows
            text = f"Ablations ({data}, rectangle metric, exact IoU, same samples): {first['method']} "
            text += fmt.rate(first.get("accuracy"), _ci(first))
            lines.append(text + "".join(f"; {r['method']} {fmt.pct(r.get('accuracy'))}" for r in rest))
    return lines


def _table(rows: list[dict]) -> list[str]:
    head = [
        "data",
        "method",
        "correct / scored",
        "accuracy (exact IoU)",
        "95% CI",
        "accuracy (legacy IoU)",
        "ms / frame",
    ]
    return fmt.table(
        head,
        [
            [
                r.get("data"),
                r["method"],
                f"{r.get('correct', '-')} / {r.get('scored', '-')}",
                fmt.pct(r.get("accuracy")),
                fmt.interval(_ci(r)),
                fmt.pct(r.get("legacy_accuracy")),
                fmt.ms(r.get("ms_per_frame")),
            ]
            for r in rows
        ],
    )


def chart(run: AblateRun):
    """One panel per data file: accuracy per method with its Wilson 95% interval."""
    groups = by_data(run)
    fig, axes = plot.new(7, 0.35 * max(len(r) for r in groups.values()) + 1.2, len(groups), 1)
    for (data, rows), (ax,) in zip(groups.items(), axes, strict=True):
        acc = np.array([100 * (r.get("accuracy") or 0) for r in rows])
        ci = np.array([[np.nan if v is None else 100 * v for v in _ci(r)] for r in rows], np.float64)
        err = np.nan_to_num(np.abs(ci - acc[:, None]).T)
        y = np.arange(len(rows))[::-1]
        ax.barh(y, acc, color=[_colour(r["method"]) for r in rows], xerr=err, capsize=3)
        ax.set_yticks(y, [r["method"] for r in rows], fontsize=7)
        ax.set(
            xlim=(0, 100),
            xlabel="rectangle-metric accuracy % (exact IoU), 95% CI",
            title=f"{run.name}: {data}",
        )
        ax.grid(alpha=0.3, axis="x")
    return fig


def _real(run: AblateRun, figures: plot.Figures, options: Options) -> list[str]:
    """Per data file of real images, the spread of samples of the full cascade's row."""
    lines = []
    for path in sorted(run.path.glob("*/cascade/predictions.h5")):
        scored = real.scored(path)
        data = Path(str(scored.pred.attrs.get("data", "")))
        if not data.is_file():
            continue
        with GraspFile(data) as f:
            if real.is_real(f):
                what = f"{run.name}, the full cascade on {data.name}"
                name = f"ablate-{run.name}-{data.stem}-real"
                lines += ["", *real.section(f, [scored], figures, name, what, options)]
    return lines


def section(runs: list[AblateRun], figures: plot.Figures, options: Options) -> list[str]:
    lines = [
        "## Ablations",
        "",
        "Each row replaces one part of the cascade (or is a peer, or a mask baseline reading the true "
        "masks), scored by the same rectangle metric on the same samples; ms / frame is the median time of "
        "one prediction in the same run.",
    ]
    for run in runs:
        path = figures.save(chart(run), f"ablate-{run.name}")
        lines += [
            "",
            f"### {run.name}",
            "",
            *_table(run.rows),
            *(["", f"**{run.note}**"] if run.note else []),
            "",
            fmt.figure(path, f"ablation accuracies, {run.name}"),
            *_real(run, figures, options),
        ]
    return lines


def _first_score(run: AblateRun) -> dict:
    """One method's score.json: the model, split and metric the whole ablation shares."""
    for path in sorted(run.path.glob("*/*/score.json")):
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
    return {}


def provenance(runs: list[AblateRun]) -> list[str]:
    out = []
    for run in runs:
        s, datas = _first_score(run), ", ".join(by_data(run))
        out.append(
            f"- ablate run {run.name}: {len(run.rows)} rows on {datas}; model {s.get('model', '?')}, "
            f"split {s.get('split') or 'all samples'}, top-{s.get('top', 1)}, exact and legacy IoU"
        )
    return out
