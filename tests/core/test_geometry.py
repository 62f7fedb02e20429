import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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
    rect_match,
)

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
