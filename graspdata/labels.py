"""Per-pixel labels made from the positive grasps, and hole-filled depth.

The label maps are a pure function of /grasps/params, /grasps/positive, the image size and the quality mode,
so a validator (or the annotator, after an edit) can regenerate them exactly.
"""

from __future__ import annotations

import cv2
import numpy as np

from graspdata.geometry import angle_bin, params_to_corners, rasterise_convex

QUALITY_MODES = ("full", "center-third")
NO_ANGLE = 255


def label_maps(
    params: np.ndarray, positive: np.ndarray, size: tuple[int, int], mode: str = "full"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quality (uint8), angle bin (uint8, 255 = none) and opening (float16, px) maps of shape `size`.

    `full` fills each positive rectangle (the paper's label); `center-third` fills only the middle third of
    its opening (GG-CNN's). A pixel is drawn when its centre lies inside the rectangle or on its boundary
    (`geometry.rasterise_convex`). Where positive rectangles overlap, the one listed last sets angle and width.
    """
    if mode not in QUALITY_MODES:
        raise ValueError(f"unknown quality mode {mode!r} (choose from {', '.join(QUALITY_MODES)})")
    h, w = size
    quality = np.zeros((h, w), np.uint8)
    angle = np.full((h, w), NO_ANGLE, np.uint8)
    width = np.zeros((h, w), np.float16)
    params = np.asarray(params, dtype=np.float64).reshape(-1, 5)[np.asarray(positive, dtype=bool)]
    if len(params) == 0:
        return quality, angle, width
    drawn = params.copy()
    if mode == "center-third":
        drawn[:, 3] /= 3.0
    bins = angle_bin(params[:, 2])
    openings = params[:, 3].astype(np.float16)
    for corners, k, opening in zip(params_to_corners(drawn), bins, openings, strict=True):
        window = rasterise_convex(corners, (h, w))
        if window is None:
            continue
        rows, cols, inside = window
        np.putmask(quality[rows, cols], inside, 1)
        np.putmask(angle[rows, cols], inside, k)
        np.putmask(width[rows, cols], inside, opening)
    return quality, angle, width


def fill_depth(depth: np.ndarray) -> np.ndarray:
    """Fill NaN holes by OpenCV inpainting (Navier-Stokes); an all-NaN image becomes zeros."""
    depth = np.asarray(depth, dtype=np.float32)
    holes = ~np.isfinite(depth)
    if not holes.any():
        return depth.copy()
    if holes.all():
        return np.zeros_like(depth)
    valid = depth[~holes]
    lo, hi = float(valid.min()), float(valid.max())
    scale = (hi - lo) or 1.0
    norm = np.where(holes, 0.0, (depth - lo) / scale).astype(np.float32)
    filled = cv2.inpaint(norm, holes.astype(np.uint8), 3, cv2.INPAINT_NS)
    out = filled * scale + lo
    out[~holes] = depth[~holes]
    return out.astype(np.float32)
