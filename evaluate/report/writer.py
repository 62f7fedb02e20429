"""report.md and its figures from run directories, written into a temporary folder and renamed into place."""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path

from evaluate.report import ablate, crossval, detector_ap, plot, rect, sim, speed, training
from evaluate.report.options import Options
from evaluate.report.runs import Run, load_runs
from graspdata import __version__
from graspdata.atomic import temporary_path
from graspdata.errors import GraspDataError

REPORT = "report.md"
ORDER = (
    "sim",
    "crossval",
    "rect",
    "ablate",
    "detector-ap",
    "speed",
    "training",
)  # the headline's and the sections' order
MODULES = {
    "training": training,
    "rect": rect,
    "ablate": ablate,
    "speed": speed,
    "detector-ap": detector_ap,
    "sim": sim,
    "crossval": crossval,
}
DRAWS_SAMPLES = ("rect", "ablate", "crossval")  # kinds whose sections take the options (they re-run bundles)


def _grouped(runs: Sequence[Run]) -> dict[str, list[Run]]:
    return {kind: [r for r in runs if r.kind == kind] for kind in ORDER if any(r.kind == kind for r in runs)}


def _loaded(runs: Sequence[Path | str | Run]) -> list[Run]:
    if not runs:
        raise GraspDataError("no runs given")
    loaded = iter(load_runs([r for r in runs if not isinstance(r, Run)]))
    return [r if isinstance(r, Run) else next(loaded) for r in runs]


def _headline(kind: str, group: list[Run], runs: Sequence[Run]) -> list[str]:
    if kind == "training":
        return training.headline(group, runs)
    return MODULES[kind].headline(group)


def headline_lines(runs: Sequence[Run]) -> list[str]:
    return [line for kind, group in _grouped(runs).items() for line in _headline(kind, group, runs)]


def headline(runs: Sequence[Path | str | Run]) -> str:
    """The headline: a line per kind of run (or run, or data file): the result that matters, its baselines."""
    return "\n".join(f"- {line}" for line in headline_lines(_loaded(runs)))


def _section(
    kind: str, group: list[Run], figures: plot.Figures, options: Options, runs: list[Run]
) -> list[str]:
    if kind in DRAWS_SAMPLES:
        return MODULES[kind].section(group, figures, options)
    if kind == "training":
        return training.section(group, figures, runs)
    return MODULES[kind].section(group, figures)


def markdown(runs: list[Run], figures: plot.Figures, options: Options) -> str:
    groups = _grouped(runs)
    body = [
        line
        for kind, group in groups.items()
        for line in ["", *_section(kind, group, figures, options, runs)]
    ]
    made = [line for kind, group in groups.items() for line in MODULES[kind].provenance(group)]
    lines = [
        "# Grasp detection report",
        "",
        f"{len(runs)} runs: " + ", ".join(f"{r.name} ({r.kind})" for r in runs) + ".",
        "",
        "## Headline",
        "",
        *(f"- {line}" for line in headline_lines(runs)),
        *body,
        "",
        "## How the numbers were made",
        "",
        *made,
        f"- report written {datetime.now(timezone.utc).isoformat(timespec='seconds')} by graspkit "
        f"{__version__} (grasp-eval report)",
    ]
    return "\n".join(lines) + "\n"


def _prepare(out: Path) -> None:
    """Refuse an output folder that holds anything but an earlier report."""
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / REPORT).is_file())):
        raise GraspDataError(f"already holds files that are not a report ({REPORT}); choose another -o", out)


def _move_into_place(tmp: Path, out: Path) -> None:
    """Rename the finished folder to `out`, replacing an earlier report there."""
    old = None
    if out.exists():
        old = temporary_path(out.with_name(out.name + ".old"))
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_report(runs: Sequence[Path | str | Run], out: Path, options: Options | None = None) -> Path:
    """Write OUT/report.md and OUT/figures/*.png for the runs; returns the report's path."""
    out = Path(out)
    loaded = _loaded(runs)
    _prepare(out)
    tmp = temporary_path(out)
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir(parents=True)
        text = markdown(loaded, plot.Figures(tmp), options or Options())
        (tmp / REPORT).write_text(text, encoding="utf-8")
        _move_into_place(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / REPORT
