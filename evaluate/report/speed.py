"""Speed results: milliseconds per stage and frames/s per model, timed on the same images in the same process,
as a table and a stacked bar chart; Y-Net against the sampling-evaluation baseline."""

from __future__ import annotations

import numpy as np

from evaluate.report import fmt, plot
from evaluate.report.runs import SpeedRun
from evaluate.speed import setup

STAGE_ORDER = ("preprocess", "detector", "network", "qnet", "ynet", "postprocess")


def stages(result: dict) -> list[str]:
    """Every stage any model reports, in pipeline order."""
    seen = {s for m in result["models"].values() for s in m.get("stages", {})}
    return [s for s in STAGE_ORDER if s in seen] + sorted(seen - set(STAGE_ORDER))


def _where(result: dict) -> str:
    threads = result.get("threads", "?")
    return f"{result.get('device', '?')}, {threads} thread{'' if threads == 1 else 's'}"


def headline(runs: list[SpeedRun]) -> list[str]:
    lines = []
    for run in runs:
        r = run.result
        models = [
            f"{name} {fmt.ms(m['total']['median_ms'])} ms ({m['fps']:.2f} frames/s)"
            for name, m in r["models"].items()
        ]
        text = f"Speed ({_where(r)}, median per frame, same images): " + ", ".join(models)
        y = r.get("ynet_vs_sampling")
        if y:
            text += f"; Y-Net {fmt.ms(y['ynet_ms'])} ms against sampling evaluation "
            text += f"{fmt.ms(y['sampling_ms'])} ms ({y['ratio']:.1f}x)"
        lines.append(text)
    return lines


def _table(result: dict) -> list[str]:
    names = stages(result)
    head = ["model", "total ms, median (IQR)", "frames/s", *[f"{s} ms" for s in names]]
    rows = []
    for model, m in result["models"].items():
        per = [fmt.ms(m["stages"][s]["median_ms"]) if s in m["stages"] else "-" for s in names]
        total = m["total"]
        rows.append(
            [model, f"{fmt.ms(total['median_ms'])} ({fmt.ms(total['iqr_ms'])})", f"{m['fps']:.2f}", *per]
        )
    return fmt.table(head, rows)


def chart(run: SpeedRun):
    """Stacked medians of the stages per model (a stage median, so the stack need not equal the total)."""
    r = run.result
    models, names = list(r["models"]), stages(r)
    fig, ((ax,),) = plot.new(7, 0.45 * len(models) + 1.3)
    left = np.zeros(len(models))
    y = np.arange(len(models))[::-1]
    for k, stage in enumerate(names):
        widths = np.array([r["models"][m]["stages"].get(stage, {}).get("median_ms", 0.0) for m in models])
        ax.barh(y, widths, left=left, color=f"C{k}", label=stage)
        left += widths
    totals = [r["models"][m]["total"]["median_ms"] for m in models]
    ax.scatter(totals, y, marker="|", s=200, color="black", label="total (median)", zorder=3)
    ax.set_yticks(y, models, fontsize=7)
    ax.set(xlabel="ms per frame (median of each stage, stacked)", title=f"{run.name}: {_where(r)}")
    fig.legend(fontsize=7, loc="outside right upper")
    return fig


def section(runs: list[SpeedRun], figures: plot.Figures) -> list[str]:
    lines = [
        "## Speed",
        "",
        "Milliseconds per frame after warm-up: the median and inter-quartile range over the timed calls "
        "(every image in every pass), per stage and end to end, every model on the same images in the same "
        "process (compare models within one run only).",
    ]
    for run in runs:
        r = run.result
        lines += ["", f"### {run.name}", "", *_table(r)]
        y = r.get("ynet_vs_sampling")
        if y:
            lines += [
                "",
                f"Y-Net {fmt.ms(y['ynet_ms'])} ms per frame against the sampling-evaluation baseline "
                f"{fmt.ms(y['sampling_ms'])} ms: {y['ratio']:.1f}x (the paper: 47 against 1,350 ms, 29x).",
            ]
        lines += [
            "",
            fmt.figure(figures.save(chart(run), f"speed-{run.name}"), f"milliseconds per stage, {run.name}"),
        ]
    return lines


def provenance(runs: list[SpeedRun]) -> list[str]:
    out = []
    for run in runs:
        r = run.result
        out.append(f"- speed {run.name}: {_where(r)}, {setup(r)}")
    return out
