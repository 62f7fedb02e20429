"""Sample figures: predicted grasps over the RGB (top-1 bold) next to the positive ground truth, and Q-Net's
heat map with the chosen points. Each rectangle is drawn as its outline and its closing axis (the line from
finger to finger, through the centre along theta)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaluate.report import plot
from evaluate.report.qmaps import QMaps, in_image
from graspdata.geometry import params_to_corners

MARGIN = 40  # px of image shown around the grasps and objects


@dataclass
class Panel:
    """One sample: its image, ranked predictions, positive ground truth, a caption and (cascades) Q maps."""

    sample_id: str
    rgb: np.ndarray
    predicted: np.ndarray  # (K, 5) ranked best first
    truth: np.ndarray  # (P, 5) positive rectangles
    caption: str
    qmaps: QMaps | None = None


def draw_rects(ax, params: np.ndarray, colour: str, width: float, alpha: float = 1.0) -> None:
    """Outlines and closing axes of (K, 5) rectangles."""
    for corners in params_to_corners(params):
        ring = np.vstack([corners, corners[:1]])
        ax.plot(ring[:, 0], ring[:, 1], color=colour, lw=width * 0.6, alpha=alpha)
        fingers = np.array([(corners[3] + corners[0]) / 2, (corners[1] + corners[2]) / 2])
        ax.plot(fingers[:, 0], fingers[:, 1], color=colour, lw=width, alpha=alpha)


def bounds(
    shape: tuple[int, ...], rects: list[np.ndarray], points: np.ndarray | None = None
) -> tuple[float, float, float, float]:
    """(u0, u1, v0, v1): the part of an image of `shape` holding the (K, 5) rectangles and the (P, 2) points,
    with a margin; the whole image when there are none."""
    h, w = shape[:2]
    pts = [params_to_corners(p).reshape(-1, 2) for p in rects if len(p)]
    if points is not None and len(points):
        pts.append(np.asarray(points, np.float64).reshape(-1, 2))
    if not pts:
        return 0.0, float(w), 0.0, float(h)
    uv = np.vstack(pts)
    u0, v0 = np.maximum(uv.min(0) - MARGIN, 0)
    u1, v1 = np.minimum(uv.max(0) + MARGIN, (w, h))
    return float(u0), float(u1), float(v0), float(v1)


def view(panel: Panel) -> tuple[float, float, float, float]:
    """(u0, u1, v0, v1): the part of the image holding the grasps and the chosen points, with a margin."""
    points = np.asarray([p[:2] for p in panel.qmaps.points]) if panel.qmaps and panel.qmaps.points else None
    return bounds(panel.rgb.shape, [panel.predicted, panel.truth], points)


def _frame(ax, panel: Panel, title: str) -> None:
    ax.imshow(panel.rgb, interpolation="antialiased")
    u0, u1, v0, v1 = view(panel)
    ax.set(xlim=(u0, u1), ylim=(v1, v0), xticks=[], yticks=[])
    ax.set_title(title, fontsize=7)


def _predicted(ax, panel: Panel) -> None:
    _frame(ax, panel, f"{panel.sample_id}\n{panel.caption}")
    if len(panel.predicted) > 1:
        draw_rects(ax, panel.predicted[1:], "orange", 1.2, alpha=0.8)
    if len(panel.predicted):
        draw_rects(ax, panel.predicted[:1], "red", 2.6)


def _truth(ax, panel: Panel) -> None:
    _frame(ax, panel, f"ground truth: {len(panel.truth)} positive rectangles")
    draw_rects(ax, panel.truth, "lime", 1.0, alpha=0.8)


def _heat(ax, panel: Panel):
    _frame(ax, panel, "Q-Net quality (crops of the objects), chosen points x")
    maps = panel.qmaps
    if maps is None or not maps.maps:
        return None
    image = ax.imshow(in_image(maps, panel.rgb.shape[:2]), cmap="jet", vmin=0.0, vmax=1.0, alpha=0.55)
    pts = np.asarray([p[:2] for p in maps.points])
    ax.scatter(pts[:, 0], pts[:, 1], marker="x", s=40, c="white", linewidths=2)
    return image


def grasp_figure(panels: list[Panel]):
    """Rows of samples: predictions (top-1 red and bold, the rest orange), ground truth (green), Q maps."""
    heat = any(p.qmaps is not None for p in panels)
    cols = 3 if heat else 2
    fig, axes = plot.new(3.0 * cols, 2.5 * len(panels), len(panels), cols)
    image = None
    for row, panel in zip(axes, panels, strict=True):
        _predicted(row[0], panel)
        _truth(row[1], panel)
        if heat:
            image = _heat(row[2], panel) or image
    if image is not None:
        fig.colorbar(image, ax=axes[:, 2].tolist(), shrink=0.6, label="Q-Net quality")
    return fig
