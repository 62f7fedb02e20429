"""Figures: matplotlib through its object API and the Agg canvas (no pyplot, no display), small PNGs."""

from __future__ import annotations

import re
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 100
FIGURES = "figures"  # the report folder's sub-folder for PNGs


def new(width: float, height: float, rows: int = 1, cols: int = 1, **kwargs):
    """(figure, axes array) of rows x cols panels, width x height inches."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, **kwargs)
    return fig, axes


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "run"


class Figures:
    """Saves figures into REPORT/figures/ under unique names; returns the paths report.md links."""

    def __init__(self, report_dir: Path):
        self.folder = Path(report_dir) / FIGURES
        self.folder.mkdir(parents=True, exist_ok=True)
        self.saved: list[Path] = []

    def save(self, fig: Figure, name: str) -> str:
        stem, n = slug(name), 1
        path = self.folder / f"{stem}.png"
        while path in self.saved:
            n += 1
            path = self.folder / f"{stem}-{n}.png"
        fig.savefig(path, dpi=DPI, metadata={"Software": None})
        self.saved.append(path)
        return f"{FIGURES}/{path.name}"
