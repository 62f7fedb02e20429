"""Exact IoU of many pairs of convex quadrilaterals at once: graspdata.geometry.polygon_iou, vectorised.

The intersection area comes from Green's theorem: the intersection's boundary is made of the parts of each
polygon's edges that lie inside the other polygon, so its area is half the sum of cross(q0, q1) over those
parts. Each part is an edge clipped to the other polygon's four half-planes (Cyrus-Beck), which is the same
fixed amount of arithmetic for every pair: no per-pair loop and no ragged vertex lists. An edge segment that
lies on an edge of the other polygon is counted once. `tests/evaluate/test_score.py` checks the result
against `polygon_iou`.

Also cheap upper bounds of the exact and of the legacy (pixel-counted) IoU of rectangle pairs, which let the
scorer skip the pairs that cannot pass the metric's threshold.
"""

from __future__ import annotations

import numpy as np

_BLOCK = 1 << 16  # pairs per block (bounds the memory of the (n, 4, 4) work arrays)


def batch_polygon_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 4, 2) and (n, 4, 2) corners of convex quadrilaterals (in order, either orientation) -> (n,) IoU."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4, 2)
    out = np.empty(len(a))
    for lo in range(0, len(a), _BLOCK):
        out[lo : lo + _BLOCK] = _iou(a[lo : lo + _BLOCK], b[lo : lo + _BLOCK])
    return out


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    origin = a.mean(axis=1, keepdims=True)  # small coordinates keep the cross products' cancellation exact
    a, b = a - origin, b - origin
    area_a, area_b = _signed_area(a), _signed_area(b)
    a = np.where((area_a < 0)[:, None, None], a[:, ::-1], a)  # counter-clockwise: interior left of each edge
    b = np.where((area_b < 0)[:, None, None], b[:, ::-1], b)
    area_a, area_b = np.abs(area_a), np.abs(area_b)
    inter = 0.5 * (_inside_cross(a, b, shared=True) + _inside_cross(b, a, shared=False))
    inter = np.clip(inter, 0.0, np.minimum(area_a, area_b))
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.minimum(inter / (area_a + area_b - inter), 1.0)
    return np.where((area_a > 0) & (area_b > 0), iou, 0.0)


def _cross(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def _signed_area(poly: np.ndarray) -> np.ndarray:
    return 0.5 * _cross(poly, np.roll(poly, -1, axis=1)).sum(axis=1)


def _inside_cross(poly: np.ndarray, other: np.ndarray, *, shared: bool) -> np.ndarray:
    """Sum over the edges of `poly` of cross(q0, q1), q0 -> q1 the part of the edge inside `other`.

    Both polygons are counter-clockwise (n, 4, 2). An edge lying on an edge of `other` that runs the same
    way is kept when `shared` (the first polygon's pass) and dropped otherwise, so it counts once; one that
    runs the opposite way is kept in both passes and cancels, as the empty intersection there requires.
    """
    p0 = poly[:, :, None, :]  # (n, edge, 1, 2)
    step = (np.roll(poly, -1, axis=1) - poly)[:, :, None, :]
    start = other[:, None, :, :]  # (n, 1, plane, 2)
    direction = (np.roll(other, -1, axis=1) - other)[:, None, :, :]
    f0 = _cross(direction, p0 - start)  # >= 0: the edge's start is inside the plane
    df = _cross(direction, step)
    parallel = df == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -f0 / df
    t0 = np.max(np.where(df > 0, t, 0.0), axis=2).clip(0.0, None)
    t1 = np.min(np.where(df < 0, t, 1.0), axis=2).clip(None, 1.0)
    outside = parallel & (f0 < 0)
    if not shared:
        outside |= parallel & (f0 == 0) & ((direction * step).sum(axis=-1) > 0)
    empty = outside.any(axis=2) | (t0 >= t1)
    seg0, seg = poly, np.roll(poly, -1, axis=1) - poly
    q0 = seg0 + seg * t0[..., None]
    q1 = seg0 + seg * t1[..., None]
    return np.where(empty, 0.0, _cross(q0, q1)).sum(axis=1)


def iou_upper_bound(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) an upper bound of the IoU of rectangle pairs given by (n, 5) params, cheap to compute.

    The intersection lies inside each rectangle and inside the other's bounding box in that rectangle's
    frame; the smallest of those areas bounds it, and the IoU grows with the intersection.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 5)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 5)
    area_a, area_b = a[:, 3] * a[:, 4], b[:, 3] * b[:, 4]
    return _ratio_bound(_intersection_bound(a, b), area_a, area_b)


def pixel_iou_upper_bound(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) an upper bound of the legacy IoU (graspdata.geometry.raster_iou: pixel centres counted) of
    rectangle pairs given by (n, 5) params.

    A convex set of area A and perimeter P holds more than A - P/2 and fewer than A + P/2 + 1 lattice
    points (Nosarzewska; Bokowski, Hadwiger and Wills), so the pixel counts are bounded by the areas; one
    more pixel of slack covers the rasteriser's edge tolerance. A rectangle reaching negative coordinates
    loses the pixels there, so its pairs get the trivial bound 1.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 5)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 5)
    perimeter_a, perimeter_b = 2 * (a[:, 3] + a[:, 4]), 2 * (b[:, 3] + b[:, 4])
    slack = np.minimum(perimeter_a, perimeter_b) / 2 + 2
    inter = _intersection_bound(a, b) + slack
    count_a = np.clip(a[:, 3] * a[:, 4] - perimeter_a / 2 - 1, 0, None)
    count_b = np.clip(b[:, 3] * b[:, 4] - perimeter_b / 2 - 1, 0, None)
    bound = _ratio_bound(inter, count_a, count_b)
    clipped = (_lowest_corner(a) < 0.5) | (_lowest_corner(b) < 0.5)
    return np.where(clipped, 1.0, bound)


def _lowest_corner(params: np.ndarray) -> np.ndarray:
    """The smallest u or v coordinate of each rectangle."""
    c, s = np.abs(np.cos(params[:, 2])), np.abs(np.sin(params[:, 2]))
    half_u, half_v = (c * params[:, 3] + s * params[:, 4]) / 2, (s * params[:, 3] + c * params[:, 4]) / 2
    return np.minimum(params[:, 0] - half_u, params[:, 1] - half_v)


def _intersection_bound(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest of both areas and of each rectangle's overlap with the other's box in its frame."""
    area_a, area_b = a[:, 3] * a[:, 4], b[:, 3] * b[:, 4]
    return np.minimum(np.minimum(area_a, area_b), np.minimum(_box_overlap(a, b), _box_overlap(b, a)))


def _ratio_bound(inter: np.ndarray, size_a: np.ndarray, size_b: np.ndarray) -> np.ndarray:
    """The largest inter / union with at most `inter` shared and at least `size_a`, `size_b` in each."""
    union = np.maximum(size_a + size_b - inter, inter)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(union > 0, np.minimum(inter / union, 1.0), 0.0)


def _box_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Area of rectangle a intersected with the bounding box of b in a's frame (x along a's opening)."""
    cos, sin = np.cos(a[:, 2]), np.sin(a[:, 2])
    du, dv = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    x, y = du * cos - dv * sin, du * sin + dv * cos  # b's centre in a's frame
    turn = b[:, 2] - a[:, 2]
    c, s = np.abs(np.cos(turn)), np.abs(np.sin(turn))
    half_x, half_y = (c * b[:, 3] + s * b[:, 4]) / 2, (s * b[:, 3] + c * b[:, 4]) / 2
    w = np.minimum(a[:, 3] / 2, x + half_x) - np.maximum(-a[:, 3] / 2, x - half_x)
    h = np.minimum(a[:, 4] / 2, y + half_y) - np.maximum(-a[:, 4] / 2, y - half_y)
    return np.clip(w, 0, None) * np.clip(h, 0, None)
