"""Grasp geometry of an object mask: its minimum-area rectangle and the mask heuristic grasp; and where a mask's
pixels are (`bounds`, `pixels`: found within its box, a tenth of the cost of searching a whole image).

An object's rectangle closes across its SHORT side, as a parallel gripper takes a long object: theta is the
direction of the short side (our convention: from +u, counter-clockwise on screen, in [0, pi)), opening the
short side's length and jaw the long side's. Both lengths count whole pixels (OpenCV measures between pixel
centres; one pixel is added, as `graspdata.sim.labels.span` counts a chord). A square has no short side: its
theta is one of its two side directions.
"""

from __future__ import annotations

import cv2
import numpy as np

from graspdata.geometry import normalize_angle


def bounds(mask: np.ndarray, margin: int = 0) -> tuple[slice, slice]:
    """Rows and columns of a 2-D mask's bounding box grown by `margin` px, clipped to the image (empty slices
    for an empty mask)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        return slice(0, 0), slice(0, 0)
    return (
        slice(max(int(rows[0]) - margin, 0), int(rows[-1]) + 1 + margin),
        slice(max(int(cols[0]) - margin, 0), int(cols[-1]) + 1 + margin),
    )


def pixels(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.nonzero of a 2-D mask (the same arrays, in the same order), searched within its bounding box: an
    object's pixels in a whole image at a tenth of the cost."""
    rows, cols = bounds(mask)
    r, c = np.nonzero(mask[rows, cols])
    return r + rows.start, c + cols.start


def min_area_rect(mask: np.ndarray) -> np.ndarray | None:
    """(5,) grasp rectangle (cx, cy, theta, opening, jaw) of the mask's minimum-area rectangle; None if empty."""
    rows, cols = pixels(mask)
    if len(rows) == 0:
        return None
    return points_rect(np.stack([cols, rows], axis=-1), pad=1.0)


def points_rect(points: np.ndarray, pad: float = 0.0) -> np.ndarray:
    """(5,) grasp rectangle across the short side of the minimum-area rectangle of (K, 2) (u, v) points.

    The angle comes from the corners of `cv2.boxPoints`, never from `cv2.minAreaRect`'s angle, whose range
    and sign changed between OpenCV versions; `pad` is added to both side lengths.
    """
    box = cv2.minAreaRect(np.asarray(points, dtype=np.float32).reshape(-1, 2))
    corners = cv2.boxPoints(box).astype(np.float64)
    edges = corners[1:3] - corners[0:2]
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    du, dv = edges[int(np.argmax(lengths))]
    theta = normalize_angle(np.arctan2(-dv, du) + np.pi / 2)  # perpendicular to the long side
    (cx, cy), _, _ = box
    return np.array([cx, cy, theta, lengths.min() + pad, lengths.max() + pad])


def mask_heuristic_grasp(
    mask: np.ndarray, rect: np.ndarray | None = None
) -> tuple[float, float, float] | None:
    """(u, v, theta): the centroid snapped to the nearest mask pixel, closing across the short side; None if empty.
    `rect` is the mask's `min_area_rect` where the caller has it already.

    The baseline of Y-Net's validation and of the simulated trials (a centroid can fall outside a bent object).
    """
    rect = min_area_rect(mask) if rect is None else rect
    if rect is None:
        return None
    rows, cols = pixels(mask)
    k = int(np.argmin((cols - cols.mean()) ** 2 + (rows - rows.mean()) ** 2))
    return float(cols[k]), float(rows[k]), float(rect[2])
