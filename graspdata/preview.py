"""A PNG picture of one sample: RGB with its rectangles, depth, and the quality label, side by side."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from graspdata.atomic import temporary_path
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.sample import Grasps, Sample

GREEN = (0, 200, 0)
RED = (0, 0, 230)
AXIS = (255, 255, 0)
_SHIFT = 4


def draw_grasps(rgb: np.ndarray, grasps: Grasps, thickness: int = 1) -> np.ndarray:
    """BGR image with each rectangle (positive green, negative red), its finger edges thick, closing axis cyan."""
    image = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    order = np.argsort(grasps.positive, kind="stable")  # positives drawn last, on top
    for corners, positive in zip(grasps.corners[order], grasps.positive[order], strict=True):
        colour = GREEN if positive else RED
        pts = np.rint(corners.astype(np.float64) * (1 << _SHIFT)).astype(np.int32)
        cv2.polylines(image, [pts], True, colour, thickness, cv2.LINE_AA, _SHIFT)
        for a, b in ((1, 2), (3, 0)):  # jaw edges = where the fingers are
            cv2.line(image, tuple(pts[a]), tuple(pts[b]), colour, thickness + 2, cv2.LINE_AA, _SHIFT)
        mid_a, mid_b = (pts[0] + pts[3]) // 2, (pts[1] + pts[2]) // 2
        cv2.line(image, tuple(mid_a), tuple(mid_b), AXIS, thickness, cv2.LINE_AA, _SHIFT)
    return image


def depth_panel(depth: np.ndarray) -> np.ndarray:
    """Depth as a colour map (near = warm), missing pixels black.

    The span runs from the 0.1st to the 99.9th percentile, so that small objects on a noisy table (under 1%
    of the pixels) still set the near end instead of the table's noise filling the whole colour range.
    """
    valid = np.isfinite(depth)
    out = np.zeros((*depth.shape, 3), np.uint8)
    if valid.any():
        lo, hi = np.percentile(depth[valid], [0.1, 99.9])
        scaled = np.clip((hi - depth) / max(hi - lo, 1e-6), 0, 1)
        coloured = cv2.applyColorMap((np.nan_to_num(scaled) * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
        out[valid] = coloured[valid]
    return out


def quality_panel(rgb: np.ndarray, quality: np.ndarray) -> np.ndarray:
    """The quality label over a dimmed grey image."""
    grey = cv2.cvtColor(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2BGR) // 3
    grey[quality > 0] = (0, 220, 255)
    return grey


def render(sample: Sample) -> np.ndarray:
    """The three panels with titles, as one BGR image."""
    thickness = max(1, round(max(sample.size) / 400))
    panels = {
        f"{sample.id}: {int(sample.grasps.positive.sum())} positive, {int((~sample.grasps.positive).sum())} negative": (
            draw_grasps(sample.rgb, sample.grasps, thickness)
        ),
        "depth (raw, black = missing)": depth_panel(sample.depth),
        "quality label": quality_panel(sample.rgb, sample.quality),
    }
    scale = max(0.7, max(sample.size) / 900)
    titled = []
    for title, panel in panels.items():
        bar = np.full((int(28 * scale) + 8, panel.shape[1], 3), 255, np.uint8)
        cv2.putText(
            bar, title, (6, int(22 * scale)), cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (0, 0, 0), 1, cv2.LINE_AA
        )
        titled.append(np.vstack([bar, panel]))
    gap = np.full((titled[0].shape[0], 6, 3), 255, np.uint8)
    return np.hstack([titled[0], gap, titled[1], gap, titled[2]])


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Encode and write a PNG atomically."""
    path = Path(path)
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise GraspDataError("could not encode PNG", path)
    tmp = temporary_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data.tobytes())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise GraspDataError(f"cannot write ({exc.strerror})", path) from None
    return path


def preview(
    file: str | Path, out: str | Path, index: int | None = None, sample_id: str | None = None
) -> Path:
    """Render sample `index` (or the one with `sample_id`) of `file` to the PNG `out`."""
    with GraspFile(file) as f:
        i = f.index_of(sample_id) if sample_id is not None else int(index or 0)
        return write_png(out, render(f.sample(i)))
