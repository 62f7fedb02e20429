"""Pictures of one image as the cascade saw it: the ground truth, the picked grasp and the other candidates, the
Q map and the height channel. `grasp-eval detect` writes one row; the report shows rows of real samples, the
worst among them, because these are what tell a user why an image fails."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from evaluate.report import plot
from evaluate.report.samples import draw_rects

HEIGHT_SPAN = (-0.01, 0.05)  # m: the height panel's colour range (objects stand 1-6 cm tall)
PANEL = (3.2, 2.8)  # inches per panel


@dataclass
class Row:
    """One image: RGB, the ranked grasps (the first is the picked one), every object's candidates
    (u, v, theta, opening px), Q-Net's quality in the image (NaN off the crops), the height map (m), the
    positive ground truth where there is one, and the part of the image to show (u0, u1, v0, v1; all of it
    when None)."""

    title: str
    rgb: np.ndarray
    grasps: np.ndarray  # (K, 5)
    candidates: list[tuple[float, float, float, float]] = field(default_factory=list)
    quality: np.ndarray | None = None
    height: np.ndarray | None = None
    truth: np.ndarray | None = None
    view: tuple[float, float, float, float] | None = None


def _frame(ax, row: Row, title: str) -> None:
    """No ticks, the title, and the row's view of the image."""
    ax.set(xticks=[], yticks=[])
    ax.set_title(title, fontsize=7)
    if row.view is not None:
        u0, u1, v0, v1 = row.view
        ax.set(xlim=(u0, u1), ylim=(v1, v0))


def _axes(ax, row: Row, title: str) -> None:
    ax.imshow(row.rgb, interpolation="antialiased")
    _frame(ax, row, title)


def _candidates(ax, candidates: list[tuple[float, float, float, float]]) -> None:
    """Each candidate as its closing axis (the line between the fingers), its opening long."""
    for u, v, theta, opening in candidates:
        half = (opening if np.isfinite(opening) and opening > 0 else 20.0) / 2
        du, dv = np.cos(theta) * half, -np.sin(theta) * half
        ax.plot([u - du, u + du], [v - dv, v + dv], color="orange", lw=0.8, alpha=0.7)


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}" + ("" if n == 1 else "s")


def _grasps(ax, row: Row) -> None:
    others = f", {_count(len(row.grasps) - 1, 'other grasp')} (yellow)" if len(row.grasps) > 1 else ""
    _axes(ax, row, f"{row.title}\npicked (red){others}\n{_count(len(row.candidates), 'candidate')} (orange)")
    _candidates(ax, row.candidates)
    if len(row.grasps) > 1:
        draw_rects(ax, row.grasps[1:], "yellow", 1.0, alpha=0.8)
    if len(row.grasps):
        draw_rects(ax, row.grasps[:1], "red", 2.4)


def _truth(ax, row: Row) -> None:
    _axes(ax, row, f"ground truth: {len(row.truth)} positive rectangles")
    draw_rects(ax, row.truth, "lime", 0.8, alpha=0.7)


def _quality(ax, row: Row):
    _axes(ax, row, "Q-Net quality over the object crops")
    if row.quality is None:
        return None
    return ax.imshow(row.quality, cmap="jet", vmin=0.0, vmax=1.0, alpha=0.55)


def _height(ax, row: Row):
    image = ax.imshow(row.height, cmap="viridis", vmin=HEIGHT_SPAN[0], vmax=HEIGHT_SPAN[1])
    _frame(ax, row, "height above the fitted support (m)")
    return image


def rows_figure(rows: list[Row], panel: tuple[float, float] = PANEL):
    """One row of panels per image: ground truth (when known), grasps, Q map, height channel; each panel
    `panel` inches."""
    truth = int(any(r.truth is not None for r in rows))
    cols = 3 + truth
    fig, axes = plot.new(panel[0] * cols, panel[1] * len(rows), len(rows), cols)
    heat = height = None
    for ax, row in zip(axes, rows, strict=True):
        if truth:
            _truth(ax[0], row) if row.truth is not None else ax[0].axis("off")
        _grasps(ax[truth], row)
        heat = _quality(ax[truth + 1], row) or heat
        height = _height(ax[truth + 2], row) if row.height is not None else height
    for image, col, label in ((heat, truth + 1, "quality"), (height, truth + 2, "height (m)")):
        if image is not None:  # under its own column, so that no bar sits between two columns of images
            fig.colorbar(
                image, ax=axes[:, col].tolist(), location="bottom", shrink=0.8, aspect=25, label=label
            )
    return fig


def overlay_figure(rgb: np.ndarray, found) -> object:
    """The one-row picture of `grasp-eval detect` (found: evaluate.detect.Detected)."""
    grasps = np.stack([g.params for g in found.grasps]) if found.grasps else np.zeros((0, 5), np.float32)
    flat = [c for per in found.candidates for c in per]
    row = Row("grasp-eval detect", rgb, grasps, flat, found.quality, found.height)
    return rows_figure([row])
