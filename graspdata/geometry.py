"""Grasp-rectangle geometry: parameters <-> corners, angles, bins, IoU and the rectangle metric.

Conventions (docs/FORMAT.md): pixel (u, v) = (column, row), v down. A rectangle is
(cx, cy, theta, opening, jaw); theta is the closing axis measured counter-clockwise on screen from +u
(toward -v), reduced to [0, pi). Corners p0..p3: p0->p1 is the opening edge, p1->p2 the jaw edge.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

ANGLE_BINS = 180
IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD = np.deg2rad(30.0)
ANGLE_TOLERANCE = 1e-6  # rad (0.00006 deg): two float32 angles 30 deg apart are 30 deg apart
_D_SIGN = np.array([-1.0, 1.0, 1.0, -1.0])[:, None]  # p0 = c - d - n, p1 = c + d - n, p2 = c + d + n, ...
_N_SIGN = np.array([-1.0, -1.0, 1.0, 1.0])[:, None]
# px: a pixel centre this close to an edge is on it, so a rectangle whose edges run through pixel centres keeps
# them all although cos/sin and float32 storage move its corners (float32(pi/2) is 4e-8 rad off: 1e-5 px
# over a 450 px edge).
EDGE_TOLERANCE = 1e-5
_VERTEX_EPS = 1e-12  # skimage's: a centre this close to a vertex is on it


def normalize_angle(theta: np.ndarray | float) -> np.ndarray | float:
    """Reduce an axis angle to [0, pi) (a closing axis has no direction)."""
    out = np.mod(theta, np.pi)
    return np.where(out >= np.pi, 0.0, out) if isinstance(out, np.ndarray) else (0.0 if out >= np.pi else out)


def angle_bin(theta: np.ndarray | float) -> np.ndarray:
    """180 one-degree bins: round(degrees(theta)) mod 180, in float64 whatever the input's type.

    Ties (exactly x.5 degrees in float64) round to the even bin, as numpy.rint does.
    """
    degrees = np.degrees(np.asarray(theta, dtype=np.float64))
    return (np.rint(degrees).astype(np.int64) % ANGLE_BINS).astype(np.uint8)


def bin_to_angle(k: np.ndarray | int) -> np.ndarray:
    """The angle (radians) that bin k decodes to: k degrees."""
    return np.deg2rad(np.asarray(k, dtype=np.float64))


def angle_diff(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Absolute difference of two axis angles modulo pi, in [0, pi/2]."""
    d = np.mod(np.asarray(a, dtype=np.float64) - b, np.pi)
    return np.minimum(d, np.pi - d)


def params_to_corners(params: np.ndarray) -> np.ndarray:
    """(M, 5) rectangles (cx, cy, theta, opening, jaw) -> (M, 4, 2) corners (u, v): p_k = c +- d +- n."""
    params = np.asarray(params, dtype=np.float64).reshape(-1, 5)
    cos, sin = np.cos(params[:, 2:3]), np.sin(params[:, 2:3])
    d = np.concatenate([cos, -sin], axis=1) * (params[:, 3:4] / 2)
    n = np.concatenate([sin, cos], axis=1) * (params[:, 4:5] / 2)
    return params[:, None, :2] + _D_SIGN * d[:, None] + _N_SIGN * n[:, None]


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


def rasterise_convex(corners: np.ndarray, size: tuple[int, int]) -> tuple[slice, slice, np.ndarray] | None:
    """The pixels of an (H, W) grid whose centre lies inside a convex polygon or on its boundary.

    Returns the window of the grid around the polygon (row and column slices) and a boolean mask over it,
    or None when the window is empty. The rule is one float64 half-plane test per edge: edge a->b keeps
    the centres p with e_u (p_v - a_v) - e_v (p_u - a_u) >= -EDGE_TOLERANCE |e| (e = b - a, the polygon on
    that side), i.e. inside or within EDGE_TOLERANCE px of the edge's line. Each edge's test is solved for u
    row by row, so the mask costs two comparisons per pixel. A degenerate polygon (zero jaw) keeps the
    centres on it; a polygon with a non-finite corner draws nothing.
    """
    poly = np.asarray(corners, dtype=np.float64).reshape(-1, 2).tolist()
    us, vs = [p[0] for p in poly], [p[1] for p in poly]
    if not all(map(math.isfinite, us + vs)):
        return None
    h, w = size
    u0, v0 = max(math.ceil(min(us) - EDGE_TOLERANCE), 0), max(math.ceil(min(vs) - EDGE_TOLERANCE), 0)
    u1 = min(math.floor(max(us) + EDGE_TOLERANCE) + 1, w)
    v1 = min(math.floor(max(vs) + EDGE_TOLERANCE) + 1, h)
    if u1 <= u0 or v1 <= v0:
        return None
    first, last = _row_span(poly, np.arange(v0, v1, dtype=np.float64))
    u = np.arange(u0, u1, dtype=np.float64)
    return slice(v0, v1), slice(u0, u1), (u >= first[:, None]) & (u <= last[:, None])


def _row_span(poly: list[list[float]], v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row v, the span [first, last] of u that every edge's half-plane keeps (one interval: convex).

    Edge a->b's test e_v (u - a_u) <= e_u (v - a_v) + slack bounds u by (e_u / e_v) v + offset, from above
    when e_v > 0 and from below when e_v < 0. A horizontal edge of a convex polygon lies on its top or
    bottom row, which the window already bounds.
    """
    edges = list(zip(poly, poly[1:] + poly[:1], strict=True))
    sign = -1.0 if sum(a[0] * b[1] - a[1] * b[0] for a, b in edges) < 0 else 1.0
    slopes, offsets, upper = [], [], []
    for (au, av), (bu, bv) in edges:
        eu, ev = (bu - au) * sign, (bv - av) * sign
        if ev != 0:
            slopes.append(eu / ev)
            offsets.append(au + (EDGE_TOLERANCE * math.hypot(eu, ev) - eu * av) / ev)
            upper.append(ev > 0)
    bound = np.multiply.outer(slopes, v) + np.asarray(offsets)[:, None]
    upper = np.asarray(upper, dtype=bool)
    return bound[~upper].max(axis=0, initial=-np.inf), bound[upper].min(axis=0, initial=np.inf)


def raster_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Legacy IoU counted on pixels, as GG-CNN and GR-ConvNet compute it (their published numbers).

    Both draw each polygon with skimage.draw.polygon (no shape) and count pixels on a canvas from pixel 0;
    `skimage_polygon` reproduces that drawing bit for bit, so pixels at negative coordinates do not count.
    """
    wa, wb = skimage_polygon(a), skimage_polygon(b)
    if wa is None or wb is None:
        return 0.0
    inter = _overlap_count(wa, wb)
    union = np.count_nonzero(wa[2]) + np.count_nonzero(wb[2]) - inter
    return 0.0 if union == 0 else inter / union


def skimage_polygon(corners: np.ndarray) -> tuple[slice, slice, np.ndarray] | None:
    """The pixels skimage.draw.polygon(v, u) draws (scikit-image >= 0.18), as a window and a mask over it.

    Its test (skimage/_shared/geometry.pyx, O'Rourke's crossing numbers) keeps a centre inside the polygon,
    on an edge or within 1e-12 of a vertex, each decided by its own float64 arithmetic, which this repeats
    operation for operation; its window starts at pixel 0. The rule is the label maps' (`rasterise_convex`)
    but not their rounding: where a corner carries a rounding error (cos(pi/2) != 0), a centre a rounding
    error outside an edge is out here and on the edge there. scikit-image < 0.18 (GG-CNN's 2018 code ran
    on it) used a half-open test instead, leaving out the right and bottom boundary pixels.
    """
    poly = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(poly).all():
        return None
    (u0, v0), (u1, v1) = np.maximum(poly.min(axis=0), 0).astype(int), np.ceil(poly.max(axis=0)).astype(int)
    if u1 < u0 or v1 < v0:
        return None
    u = np.arange(u0, u1 + 1, dtype=np.float64)[None, :]
    v = np.arange(v0, v1 + 1, dtype=np.float64)[:, None]
    right = np.zeros((len(v), u.shape[1]), np.uint8)
    left, vertex = right.copy(), np.zeros(right.shape, bool)
    x1, y1 = poly[-1, 0] - u, poly[-1, 1] - v
    with np.errstate(divide="ignore", invalid="ignore"):
        for xp, yp in poly:
            x0, y0 = xp - u, yp - v
            vertex |= (np.abs(x0) < _VERTEX_EPS) & (np.abs(y0) < _VERTEX_EPS)
            crossing = (x0 * y1 - x1 * y0) / (y1 - y0)
            right += ((y0 > 0) != (y1 > 0)) & (crossing > 0)
            left += ((y0 < 0) != (y1 < 0)) & (crossing < 0)
            x1, y1 = x0, y0
    inside = vertex | ((right & 1) != (left & 1)) | (right & 1 == 1)
    return slice(v0, v1 + 1), slice(u0, u1 + 1), inside


def _overlap_count(wa: tuple[slice, slice, np.ndarray], wb: tuple[slice, slice, np.ndarray]) -> int:
    """How many pixels two windows with masks (rasterise_convex, skimage_polygon) both cover."""
    (ra, ca, ma), (rb, cb, mb) = wa, wb
    r0, r1 = max(ra.start, rb.start), min(ra.stop, rb.stop)
    c0, c1 = max(ca.start, cb.start), min(ca.stop, cb.stop)
    if r1 <= r0 or c1 <= c0:
        return 0
    sub_a = ma[r0 - ra.start : r1 - ra.start, c0 - ca.start : c1 - ca.start]
    sub_b = mb[r0 - rb.start : r1 - rb.start, c0 - cb.start : c1 - cb.start]
    return int(np.count_nonzero(sub_a & sub_b))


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
    close = angle_diff(pred[2], truth[:, 2]) <= angle_threshold + ANGLE_TOLERANCE
    if not close.any():
        return False
    iou_fn = polygon_iou if iou == "polygon" else raster_iou
    pc = params_to_corners(pred)[0]
    return any(iou_fn(pc, tc) > iou_threshold for tc in params_to_corners(truth[close]))
