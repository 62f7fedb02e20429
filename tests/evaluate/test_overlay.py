"""The real-image pictures' layout: colour bars under their own columns, counts in the titles."""

from __future__ import annotations

import numpy as np

from evaluate.report.overlay import Row, rows_figure


def _row(grasps: int, candidates: int) -> Row:
    rgb = np.zeros((40, 60, 3), np.uint8)
    params = np.tile(np.float32([[30, 20, 0.3, 10, 5]]), (grasps, 1))
    quality, height = np.full((40, 60), 0.5, np.float32), np.zeros((40, 60), np.float32)
    return Row(
        "s/1\ntop-1 correct, IoU 0.50",
        rgb,
        params,
        [(30.0, 20.0, 0.3, 10.0)] * candidates,
        quality,
        height,
        params,
    )


def test_each_colour_bar_lies_under_its_own_column_below_every_image():
    fig = rows_figure([_row(2, 1), _row(1, 3)])
    fig.canvas.draw()
    bars = [ax for ax in fig.axes if hasattr(ax, "_colorbar")]
    panels = [ax for ax in fig.axes if ax not in bars]
    assert len(bars) == 2 and len(panels) == 8
    bottom = min(ax.get_position().y0 for ax in panels)
    for bar, column in zip(
        bars, (2, 3), strict=True
    ):  # the Q map's and the height's, right of truth and grasps
        box = bar.get_position()
        assert box.y1 < bottom
        panel = panels[column].get_position()
        assert panel.x0 <= (box.x0 + box.x1) / 2 <= panel.x1


def test_the_grasp_panel_counts_in_the_singular_and_the_plural():
    fig = rows_figure([_row(2, 1), _row(3, 24)])
    titles = [ax.get_title() for ax in fig.axes if "picked (red)" in ax.get_title()]
    assert titles[0].endswith("picked (red), 1 other grasp (yellow)\n1 candidate (orange)")
    assert titles[1].endswith("picked (red), 2 other grasps (yellow)\n24 candidates (orange)")
