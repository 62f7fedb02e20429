"""Training runs: what each reached next to its same-run baselines, the curves, how it was trained."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any

from evaluate.report import fmt, plot, tested
from evaluate.report.metrics import CURVES, SHORT, baselines_of, label, value
from evaluate.report.runs import Run, TrainingRun

SELECTION = "selection (validation set that chose the checkpoint)"  # what a run's best validation value is
SCORED = "the same weights scored in this report (a test part unless marked)"


def val_rows(run: TrainingRun) -> list[dict[str, Any]]:
    return [r for r in run.metrics if r.get("phase") == "val"]


def at_best(run: TrainingRun) -> dict[str, Any]:
    """The validation row of the best step (else the last validation values)."""
    step = run.summary.get("best_step")
    rows = [r for r in val_rows(run) if r.get("step") == step]
    return rows[-1] if rows else dict(run.summary.get("last_val") or {})


def best_metric(run: TrainingRun) -> str:
    return str(run.summary.get("best_metric") or (CURVES.get(run.net) or [("val_loss", [])])[0][0])


def reached(run: TrainingRun) -> str:
    """'angle within 30 deg 36.4% at step 100 (random angle 30.9%, mask rectangle 36.1%)'."""
    metric, row, s = best_metric(run), at_best(run), run.summary
    text = f"{label(metric)} {value(metric, s.get('best_value'))} at step {s.get('best_step')}"
    bases = [f"{SHORT.get(b, b)} {value(b, row.get(b))}" for b in baselines_of(run.net, metric) if b in row]
    return text + (f" ({', '.join(bases)})" if bases else " (no baseline in the run)")


def caveat(run: TrainingRun) -> str:
    """What the run's validation was where it chose nothing (crossval folds, keep_best off); its end warning."""
    config, warning = run.record.get("config", {}), run.summary.get("warning")
    said = f" (warning: {warning})" if warning else ""
    if config.get("val_fold") is False:
        return " (val_fold=false: measured on the training part, it chose nothing)" + said
    if config.get("keep_best") is False:
        return " (keep_best=false: no checkpoint was kept by it)" + said
    return said


def on_test(run: TrainingRun, found: list[tested.Scoring]) -> str:
    """The scores of the run's weights among the report's runs (marked where not a test part), or none."""
    return "; ".join(tested.of(run, found)) or "none in this report"


def title(run: TrainingRun) -> str:
    return run.name if run.name == run.net else f"{run.name} ({run.net})"


def samples_per_s(run: TrainingRun) -> float | None:
    values = [r["samples_per_s"] for r in run.timings if isinstance(r.get("samples_per_s"), float)]
    return statistics.median(values) if values else None


def _headline_run(run: TrainingRun, found: list[tested.Scoring]) -> str:
    """'ynet angle within 30 deg 36.4% at step 100 (...) [scored: rect run test (...): cascade 50.0% ...]'."""
    scored = tested.of(run, found)
    return f"{title(run)} {reached(run)}{caveat(run)}" + (f" [scored: {'; '.join(scored)}]" if scored else "")


def headline(runs: list[TrainingRun], others: Sequence[Run] = ()) -> list[str]:
    """One line: each run's selection figure with its same-run baselines, and where its weights were tested."""
    if not runs:
        return []
    found = tested.scores(others)
    return [
        f"Training, {SELECTION}, best step, same-run baselines: "
        + "; ".join(_headline_run(r, found) for r in runs)
    ]


def _table(runs: list[TrainingRun], found: list[tested.Scoring]) -> list[str]:
    head = [
        "run",
        "net",
        "steps",
        SELECTION,
        "same-run baselines at that step",
        SCORED,
        "samples/s (median)",
        "train / val items",
    ]
    rows = []
    for r in runs:
        s, metric, row = r.summary, best_metric(r), at_best(r)
        bases = ", ".join(f"{label(b)} {value(b, row.get(b))}" for b in baselines_of(r.net, metric)) or "none"
        data = s.get("data", {})
        rows.append(
            [
                r.name,
                r.net,
                f"{s.get('step')} / {s.get('steps')}"
                + (" (its last validation pending)" if s.get("val_pending") else ""),
                f"{label(metric)} {value(metric, s.get('best_value'))} at step {s.get('best_step')}{caveat(r)}",
                bases,
                on_test(r, found),
                fmt.num(samples_per_s(r)),
                f"{data.get('train_items', '-')} / {data.get('val_items', '-')}",
            ]
        )
    return fmt.table(head, rows)


def _line(ax, rows: list[dict[str, Any]], key: str, style: str, **kwargs) -> None:
    """Plot column `key` of `rows` against the step, if it has any value."""
    pairs = [(r["step"], r[key]) for r in rows if isinstance(r.get(key), float)]
    if pairs:
        ax.plot(*zip(*pairs, strict=True), style, **kwargs)


def _groups(run: TrainingRun) -> list[tuple[str, list[str]]]:
    """The validation metrics to draw, each with its baselines (an unknown net: its rates and accuracies)."""
    known = CURVES.get(run.net)
    if known:
        return known
    row = val_rows(run)[0] if val_rows(run) else {}
    return [(k, []) for k in row if k.endswith(("acc", "rate"))]


def curves(run: TrainingRun, figures: plot.Figures) -> str:
    """Train loss and validation loss; the validation metrics, each with its same-run baselines dashed."""
    fig, ((loss, metrics),) = plot.new(8, 2.8, 1, 2)
    _line(loss, [r for r in run.metrics if r.get("phase") == "train"], "loss", "-", label="train loss")
    _line(loss, val_rows(run), "val_loss", "o-", label="validation loss")
    loss.set(xlabel="step", title=f"{run.name}: loss")
    for n, (metric, bases) in enumerate(_groups(run)):
        colour = f"C{n % 10}"
        _line(metrics, val_rows(run), metric, "o-", color=colour, label=label(metric))
        for base, style in zip(bases, ("--", ":"), strict=False):
            _line(metrics, val_rows(run), base, style, marker=".", color=colour, label=label(base))
    metrics.set(xlabel="step", title="validation; dashed, dotted: baselines")
    for ax in (loss, metrics):
        if ax.lines:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return figures.save(fig, f"training-{run.name}")


def section(runs: list[TrainingRun], figures: plot.Figures, others: Sequence[Run] = ()) -> list[str]:
    lines = [
        "## Training runs",
        "",
        f"The {SELECTION} column is a selection figure, not a result: the best of the run's validations, on "
        "the very set that chose the checkpoint (and so biased upward). It stands next to the baselines the "
        "same validation computed (Y-Net: a random angle and the object mask rectangle's angle; Q-Net: the "
        "crop centre and a random mask pixel; AP and the peers' rectangle metric have none in the run). The "
        "results are the test-part scores of the same weights: a rect, ablate, crossval or score run of this "
        "report whose bundle holds them is named beside the run (a score run: `grasp-train score`, the run's "
        "own validation metric and its baselines on other samples).",
        "",
        *_table(runs, tested.scores(others)),
    ]
    for run in runs:
        lines += [
            "",
            f"### {run.name}",
            "",
            fmt.figure(curves(run, figures), f"training curves of {run.name}"),
        ]
    return lines


def provenance(runs: list[TrainingRun]) -> list[str]:
    lines = []
    for r in runs:
        c, data, env = r.record.get("config", {}), r.summary.get("data", {}), r.env
        device = env.get("device", "?") + (f" ({env['cuda']})" if env.get("cuda") else "")
        lines.append(
            f"- training run {r.name} ({r.net}, {r.record.get('origin', '?')}): {c.get('steps')} steps of "
            f"batch {c.get('batch_size')}, seed {c.get('seed')}; data {', '.join(data.get('files', [])) or '?'}, "
            f"split {data.get('split') or '-'}; {device}, {env.get('threads', '?')} threads, world size "
            f"{env.get('world_size', 1)}, torch {env.get('torch', '?')}, commit {env.get('git_commit', '?')}"
        )
    return lines
