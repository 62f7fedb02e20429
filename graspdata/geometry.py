"""Grasp-rectangle geometry: parameters <-> corners, angles, bins, IoU and the rectangle metric.

Conventions (docs/FORMAT.md): pixel (u, v) = (column, row), v down. A rectangle is
(cx, cy, theta, opening, jaw); theta is the closing axis measured counter-clockwise on screen from +u
(toward -v), reduced to [0, pi). Corners p0..p3: p0->p1 is the opening edge, p1->p2 the jaw edge.
"""

from __future__ import annotations

import cv2
import numpy as np

ANGLE_BINS = 180
IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD = np.deg2rad(30.0)


def normalize_angle(theta: np.ndarray | float) -> np.ndarray | float:
    """Reduce an axis angle to [0, pi) (a closing axis has no direction)."""
    out = np.mod(theta, np.pi)
    return np.where(out >= np.pi, 0.0, out) if isinstance(out, np.ndarray) else (0.0 if out >= np.pi else out)


def angle_bin(theta: np.ndarray | float) -> np.ndarray:
    """180 one-degree bins: round(degrees(theta)) mod 180."""
    return (np.rint(np.degrees(theta)).astype(np.int64) % ANGLE_BINS).astype(np.uint8)


def bin_to_angle(k: np.ndarray | int) -> np.ndarray:
    """The angle (radians) that bin k decodes to: k degrees."""
    return np.deg2rad(np.asarray(k, dtype=np.float64))


def angle_diff(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Absolute difference of two axis angles modulo pi, in [0, pi/2]."""
    d = np.mod(np.asarray(a, dtype=np.float64) - b, np.pi)
    return np.minimum(d, np.pi - d)


def params_to_corners(params: np.ndarray) -> np.ndarray:
    """(M, 5) rectangles (cx, cy, theta, opening, jaw) -> (M, 4, 2) corners (u, v)."""
    params = np.asarray(params, dtype=np.float64).reshape(-1, 5)
    cx, cy, theta, opening, jaw = params.T
    d = np.stack([np.cos(theta), -np.sin(theta)], axis=-1) * (opening / 2)[:, None]
    n = np.stack([np.sin(theta), np.cos(theta)], axis=-1) * (jaw / 2)[:, None]
    c = np.stack([cx, cy], axis=-1)
    return np.stack([c - d - n, c + d - n, c + d + n, c - d + n], axis=1)


def corners_to_params(corners: np.ndarray) -> np.ndarray:
    """(M, 4, 2) corners -> (M, 5) rectangles; theta from p0->p1, opening |p0p1|, jaw |p1p2|."""
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    centre = corners.mean(axis=1)
    e01 = corners[:, 1] - corners[:, 0]
    e12 = corners[:, 2] - corners[:, 1]
    theta = normalize_angle(np.arctan2(-e01[:, 1], e01[:, 0]))
    opening = np.hypot(e01[:, 0], e01[:, 1])
    jaw = np.hypot(e12[:, 0], e12[:, 1])
    return np.stack([centre[:, 0], centre[:, 1], theta, opening, jaw], axis=-1)


def polygon_area(corners: np.ndarray) -> float:
    """Area of a convex quadrilateral (its convex hull for a badly ordered one)."""
    return abs(_signed_area(_convex(corners)))


def _convex(corners: np.ndarray) -> np.ndarray:
    """The convex hull of the points, vertices in float64 (OpenCV picks them, the coordinates stay exact)."""
    points = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    index = cv2.convexHull(points.astype(np.float32), returnPoints=False).ravel()
    return points[index]


def clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Intersection of two convex polygons (Sutherland-Hodgman), as (K, 2) vertices.

    Written here because cv2.intersectConvexConvex returns the larger polygon when the two share a
    collinear edge (e.g. nested rectangles of equal width), which happens often with labelled grasps.
    """
    out = np.asarray(subject, dtype=np.float64).reshape(-1, 2)
    clip = np.asarray(clip, dtype=np.float64).reshape(-1, 2)
    if _signed_area(clip) < 0:
        clip = clip[::-1]
    for a, b in zip(clip, np.roll(clip, -1, axis=0), strict=True):
        if len(out) == 0:
            break
        edge = b - a
        side = edge[0] * (out[:, 1] - a[1]) - edge[1] * (out[:, 0] - a[0])  # >= 0: inside (left of a->b)
        nxt, side_nxt = np.roll(out, -1, axis=0), np.roll(side, -1)
        kept = []
        for p, q, sp, sq in zip(out, nxt, side, side_nxt, strict=True):
            if sp >= 0:
                kept.append(p)
            if (sp >= 0) != (sq >= 0):
                kept.append(p + (q - p) * (sp / (sp - sq)))
        out = np.asarray(kept).reshape(-1, 2)
    return out


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Exact intersection over union of two convex quadrilaterals given by their (4, 2) corners."""
    pa, pb = _convex(a), _convex(b)
    area_a, area_b = abs(_signed_area(pa)), abs(_signed_area(pb))
    if area_a <= 0 or area_b <= 0:
        return 0.0
    inter = clip_convex(pa, pb)
    inter_area = abs(_signed_area(inter)) if len(inter) >= 3 else 0.0
    return min(inter_area / (area_a + area_b - inter_area), 1.0)


def raster_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Legacy IoU counted on the integer pixel grid, as GG-CNN's evaluation rasterises rectangles."""
    a = np.asarray(a, dtype=np.float64).reshape(4, 2)
    b = np.asarray(b, dtype=np.float64).reshape(4, 2)
    lo = np.floor(np.minimum(a.min(0), b.min(0))).astype(int) - 1
    hi = np.ceil(np.maximum(a.max(0), b.max(0))).astype(int) + 2
    shape = (hi[1] - lo[1], hi[0] - lo[0])
    ma, mb = np.zeros(shape, np.uint8), np.zeros(shape, np.uint8)
    cv2.fillPoly(ma, [np.rint(a - lo).astype(np.int32)], 1)
    cv2.fillPoly(mb, [np.rint(b - lo).astype(np.int32)], 1)
    union = np.count_nonzero(ma | mb)
    return 0.0 if union == 0 else np.count_nonzero(ma & mb) / union


def rect_match(
    pred: np.ndarray,
    truth: np.ndarray,
    *,
    iou: str = "polygon",
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold: float = ANGLE_THRESHOLD,
) -> bool:
    """The rectangle metric: IoU > threshold and angle difference <= 30 deg with some (K, 5) truth rectangle.

    `truth` holds the positive ground-truth rectangles only; `iou` is "polygon" (exact) or "raster" (legacy).
    """
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 5)
    pred = np.asarray(pred, dtype=np.float64).reshape(5)
    close = angle_diff(pred[2], truth[:, 2]) <= angle_threshold + 1e-9
    if not close.any():
        return False
    iou_fn = polygon_iou if iou == "polygon" else raster_iou
    pc = params_to_corners(pred)[0]
    return any(iou_fn(pc, tc) > iou_threshold for tc in params_to_corners(truth[close]))
