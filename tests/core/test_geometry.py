import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from skimage.draw import polygon as skimage_draw_polygon

from graspdata.geometry import (
    angle_bin,
    angle_diff,
    bin_to_angle,
    corners_to_params,
    normalize_angle,
    params_to_corners,
    polygon_area,
    polygon_iou,
    raster_iou,
    rasterise_convex,
    rect_match,
    skimage_polygon,
)
from tests.core.pixel_rule import distance_outside, inside, random_rects

coord = st.floats(0, 640, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)
length = st.floats(2, 200, allow_nan=False)
rect = st.tuples(coord, coord, angle, length, length).map(np.array)


@given(rect)
def test_params_corners_round_trip(p):
    back = corners_to_params(params_to_corners(p))[0]
    assert np.allclose(back[[0, 1, 3, 4]], p[[0, 1, 3, 4]], atol=1e-6)
    assert angle_diff(back[2], p[2]) < 1e-6
    assert 0 <= back[2] < np.pi


@given(rect)
def test_corner_order_and_area(p):
    c = params_to_corners(p)[0]
    assert np.isclose(np.linalg.norm(c[1] - c[0]), p[3])
    assert np.isclose(np.linalg.norm(c[2] - c[1]), p[4])
    assert np.isclose(polygon_area(c), p[3] * p[4], rtol=1e-4)


def test_theta_is_counter_clockwise_on_screen():
    # theta = 90 deg: the closing axis points up the screen, toward -v.
    c = params_to_corners([100, 100, np.pi / 2, 40, 10])[0]
    assert np.allclose(c[1] - c[0], [0, -40], atol=1e-9)
    assert np.isclose(corners_to_params(c)[0, 2], np.pi / 2)
    # 30 deg: axis goes right and up.
    d = params_to_corners([0, 0, np.pi / 6, 2, 1])[0]
    e = d[1] - d[0]
    assert e[0] > 0 and e[1] < 0


@given(st.floats(-100, 100, allow_nan=False))
def test_normalize_angle_range(t):
    n = normalize_angle(t)
    assert 0 <= n < np.pi
    assert angle_diff(n, t) < 1e-9


def test_angle_bins():
    assert angle_bin(np.deg2rad(179.6)) == 0
    assert angle_bin(np.deg2rad(0.4)) == 0
    assert angle_bin(np.deg2rad(90.0)) == 90
    assert angle_bin(np.deg2rad(-1.0)) == 179
    assert np.allclose(bin_to_angle(45), np.pi / 4)
    assert angle_bin(np.deg2rad(np.arange(180.0))).tolist() == list(range(180))


def test_angle_diff_is_modulo_180():
    assert np.isclose(np.degrees(angle_diff(np.deg2rad(179), np.deg2rad(1))), 2)
    assert np.isclose(np.degrees(angle_diff(np.deg2rad(90), 0)), 90)
    assert np.isclose(angle_diff(np.pi, 0), 0)


@given(rect, rect)
@settings(max_examples=200)
def test_polygon_iou_symmetric_and_bounded(a, b):
    ca, cb = params_to_corners(a)[0], params_to_corners(b)[0]
    iou = polygon_iou(ca, cb)
    assert 0 <= iou <= 1 + 1e-9
    assert np.isclose(iou, polygon_iou(cb, ca), atol=1e-6)
    assert np.isclose(polygon_iou(ca, ca), 1, atol=1e-5)


def test_polygon_iou_exact_value():
    a = params_to_corners([50, 50, 0, 20, 10])[0]
    b = params_to_corners([60, 50, 0, 20, 10])[0]  # half overlap: 100 / (200 + 200 - 100)
    assert np.isclose(polygon_iou(a, b), 1 / 3, atol=1e-6)
    c = params_to_corners([50, 50, np.pi / 2, 20, 10])[0]  # a cross: 10x10 overlap
    assert np.isclose(polygon_iou(a, c), 100 / 300, atol=1e-6)


def test_raster_iou_close_to_exact_for_large_rectangles():
    a = params_to_corners([200, 200, 0.3, 120, 60])[0]
    b = params_to_corners([215, 205, 0.4, 120, 60])[0]
    assert abs(raster_iou(a, b) - polygon_iou(a, b)) < 0.03
    assert raster_iou(a, params_to_corners([900, 900, 0, 10, 10])[0]) == 0


def test_rect_match_thresholds():
    truth = np.array([[100, 100, np.deg2rad(10), 40, 20]])
    assert rect_match([100, 100, np.deg2rad(39), 40, 20], truth)
    assert not rect_match([100, 100, np.deg2rad(41), 40, 20], truth)
    assert rect_match([100, 100, np.deg2rad(170), 40, 20], truth)  # 20 deg apart modulo 180
    assert not rect_match([130, 100, np.deg2rad(10), 40, 20], truth)  # IoU 10/70
    assert not rect_match([100, 100, 0, 40, 20], np.zeros((0, 5)))


@pytest.mark.parametrize("iou", ["polygon", "raster"])
def test_rect_match_any_truth(iou):
    truth = np.array([[0, 0, 0, 10, 10], [100, 100, 1.0, 40, 20]])
    assert rect_match([102, 101, 1.1, 40, 20], truth, iou=iou)


def full_mask(window, size: tuple[int, int]) -> np.ndarray:
    """A (rows, cols, mask) window as a boolean image of `size`."""
    out = np.zeros(size, bool)
    if window is not None:
        rows, cols, mask = window
        out[rows, cols] = mask
    return out


def drawn_by_skimage(corners: np.ndarray, size: tuple[int, int], clip: bool = True) -> np.ndarray:
    rr, cc = skimage_draw_polygon(corners[:, 1], corners[:, 0], size if clip else None)
    out = np.zeros(size, bool)
    out[rr, cc] = True
    return out


SIZE = (60, 80)
RECTS = random_rects(np.random.default_rng(0), 1200, SIZE)


def test_rasterise_convex_keeps_the_centres_inside_or_on_the_boundary():
    for p in RECTS:
        corners = params_to_corners(p)[0]
        for order in (corners, corners[::-1]):  # either orientation
            assert np.array_equal(full_mask(rasterise_convex(order, SIZE), SIZE), inside(p, SIZE)), p


def test_rasterise_convex_differs_from_skimage_only_at_rounding_ties():
    """skimage.draw.polygon has the same rule; only its float rounding at centres on an edge differs."""
    differing = []
    for i, p in enumerate(RECTS):
        corners = params_to_corners(p)[0]
        differ = full_mask(rasterise_convex(corners, SIZE), SIZE) != drawn_by_skimage(corners, SIZE)
        assert np.all(np.abs(distance_outside(p, SIZE)[differ]) < 1e-5), p
        if differ.any():
            differing.append(i)
    assert differing and all(i % 3 == 0 for i in differing)  # only rectangles made with boundary ties


def test_rasterise_convex_boundary_and_degenerate_cases():
    size = (20, 20)
    square = np.array([[2.0, 3.0], [6.0, 3.0], [6.0, 7.0], [2.0, 7.0]])  # edges through pixel centres
    assert full_mask(rasterise_convex(square, size), size).sum() == 25
    upright = params_to_corners([10.5, 10.0, np.float32(np.pi / 2), 8.0, 3.0])[0]  # float32 theta: 4e-8 off
    assert full_mask(rasterise_convex(upright, size), size).sum() == 4 * 9  # u 9..12 (edges 9, 12), v 6..14
    segment = params_to_corners([5.0, 5.0, np.pi / 4, 4 * np.sqrt(2), 0.0])[0]  # zero jaw: a diagonal
    assert np.argwhere(full_mask(rasterise_convex(segment, size), size)).tolist() == [
        [3, 7],
        [4, 6],
        [5, 5],
        [6, 4],
        [7, 3],
    ]
    assert rasterise_convex(square + 30, size) is None
    assert rasterise_convex(np.full((4, 2), np.nan), size) is None


def test_skimage_polygon_is_skimage_draw_polygon():
    """Pixel for pixel, rounding ties included, any orientation, corners rounded to whole pixels as GG-CNN
    loads Cornell's, and pixels at negative coordinates left out."""
    canvas = (SIZE[0] + 40, SIZE[1] + 40)  # room for every rectangle: skimage is called without a shape
    for i, p in enumerate(RECTS):
        corners = params_to_corners(p)[0]
        corners = np.round(corners) if i % 4 == 1 else corners
        for order in (corners, corners[::-1]):
            expected = drawn_by_skimage(order, canvas, clip=False)
            assert np.array_equal(full_mask(skimage_polygon(order), canvas), expected), p


def ggcnn_iou(a: np.ndarray, b: np.ndarray) -> float:
    """GG-CNN's Grasp.iou (GR-ConvNet's too) without its angle test: skimage polygons on a canvas from 0."""
    rr1, cc1 = skimage_draw_polygon(a[:, 1], a[:, 0])
    rr2, cc2 = skimage_draw_polygon(b[:, 1], b[:, 0])
    try:
        r_max, c_max = max(rr1.max(), rr2.max()) + 1, max(cc1.max(), cc2.max()) + 1
    except ValueError:
        return 0
    canvas = np.zeros((r_max, c_max))
    canvas[rr1, cc1] += 1
    canvas[rr2, cc2] += 1
    union = np.sum(canvas > 0)
    return 0 if union == 0 else np.sum(canvas == 2) / union


def test_raster_iou_is_the_published_skimage_iou():
    rng = np.random.default_rng(1)
    shift = np.column_stack([rng.normal(0, 3, (len(RECTS), 2)), rng.normal(0, 0.3, len(RECTS))])
    preds = RECTS.copy()
    preds[:, :3] += shift
    preds[:, 3] *= rng.uniform(0.7, 1.3, len(RECTS))
    overlapping = 0
    for t, p in zip(params_to_corners(RECTS), params_to_corners(preds), strict=True):
        expected = ggcnn_iou(p, t)
        assert raster_iou(p, t) == expected
        overlapping += expected > 0
    assert overlapping > len(RECTS) / 2  # the pairs overlap: real intersections are compared


def test_raster_iou_drops_negative_pixels_as_skimage_does():
    a = params_to_corners([0.0, 0.0, 0.0, 10.0, 10.0])[0]  # only its quarter at u, v >= 0: 6 x 6 pixels
    b = params_to_corners([3.0, 3.0, 0.0, 6.0, 6.0])[0]  # u, v in 0..6: 7 x 7, of which 6 x 6 overlap a
    assert raster_iou(a, b) == 36 / 49
    assert raster_iou(a - 20, b) == 0


def exact_half_degree(k: int) -> float:
    """A float64 theta whose degrees are exactly k + 0.5 in float64, or NaN when none lies next to it."""
    theta = np.deg2rad(k + 0.5)
    for step in range(-4, 5):
        t = theta + step * np.spacing(theta)
        if np.degrees(t) == k + 0.5:
            return t
    return np.nan


def test_angle_bin_ties_round_half_to_even():
    ties = {k: exact_half_degree(k) for k in range(180)}
    found = {k: t for k, t in ties.items() if np.isfinite(t)}
    assert len(found) > 90
    for k, t in found.items():
        assert angle_bin(t) == (k + k % 2) % 180  # 0.5 -> 0, 1.5 -> 2, 179.5 -> 180 = 0
        assert angle_bin(np.array([t])).tolist() == [(k + k % 2) % 180]


def test_angle_bin_of_float32_is_the_bin_of_its_exact_value():
    """A float32 theta near x.5 degrees gets the bin of its exact value, not of a float32 rounding."""
    rng = np.random.default_rng(2)
    degrees = np.repeat(np.arange(180) + 0.5, 20) + rng.uniform(-2e-5, 2e-5, 3600)
    theta32 = np.deg2rad(degrees).astype(np.float32)
    expected = [round(math.degrees(float(t))) % 180 for t in theta32]
    assert angle_bin(theta32).tolist() == expected
    assert angle_bin(theta32).tolist() == angle_bin(theta32.astype(np.float64)).tolist()


def test_rect_match_accepts_float32_angles_exactly_30_degrees_apart():
    """float32 storage moves an angle by up to ~1e-7 rad; 30 deg apart must still count as within 30 deg."""
    hits = 0
    for k in range(360):
        a = np.float32(np.deg2rad(k * 0.5))
        b = np.float32(np.deg2rad(k * 0.5 + 30.0) % np.pi)
        box = [50.0, 50.0, 0.0, 40.0, 20.0]
        hits += rect_match(np.array([*box[:2], a, *box[3:]]), np.array([[*box[:2], b, *box[3:]]]))
    assert hits == 360
