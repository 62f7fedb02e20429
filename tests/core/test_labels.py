import numpy as np
import pytest

from graspdata.labels import NO_ANGLE, fill_depth, label_maps


def test_full_mode_fills_the_rectangle():
    params = np.array([[50, 40, 0.0, 20, 10]])
    q, a, w = label_maps(params, [True], (80, 100), "full")
    assert np.count_nonzero(q) == 21 * 11  # pixel centres inside or on the boundary: u 40..60, v 35..45
    assert q[40, 50] == 1 and q[40, 59] == 1 and q[40, 62] == 0 and q[46, 50] == 0
    assert a[40, 50] == 0 and a[0, 0] == NO_ANGLE
    assert w[40, 50] == 20 and w[0, 0] == 0


def test_center_third_shrinks_the_opening_only():
    params = np.array([[50, 40, 0.0, 30, 10]])
    full, _, _ = label_maps(params, [True], (80, 100), "full")
    third, _, width = label_maps(params, [True], (80, 100), "center-third")
    assert np.count_nonzero(full) == 31 * 11
    assert np.count_nonzero(third) == 11 * 11  # opening 10 px: u 45..55
    assert third[40, 50] == 1 and third[40, 60] == 0 and third[44, 50] == 1
    assert width[40, 50] == 30  # the width map keeps the real opening


def test_negatives_draw_nothing_and_last_positive_wins():
    params = np.array([[50, 40, 0.0, 20, 10], [50, 40, np.pi / 2, 20, 10], [10, 10, 0, 8, 8]])
    q, a, _ = label_maps(params, [True, True, False], (80, 100))
    assert a[40, 50] == 90
    assert q[10, 10] == 0


def test_rectangles_outside_the_image_are_clipped():
    params = np.array([[-50, -50, 0.3, 20, 10], [98, 78, 0.3, 30, 10]])
    q, _, _ = label_maps(params, [True, True], (80, 100))
    assert q[79, 99] == 1 and q[:10, :10].sum() == 0


def test_unknown_mode():
    with pytest.raises(ValueError, match="unknown quality mode"):
        label_maps(np.zeros((0, 5)), [], (4, 4), "gaussian")


def test_fill_depth_fills_holes_and_keeps_values():
    depth = np.linspace(0.5, 0.9, 64 * 64, dtype=np.float32).reshape(64, 64)
    holed = depth.copy()
    holed[20:24, 30:34] = np.nan
    filled = fill_depth(holed)
    assert np.isfinite(filled).all()
    assert np.array_equal(filled[~np.isnan(holed)], depth[~np.isnan(holed)])
    assert np.abs(filled[20:24, 30:34] - depth[20:24, 30:34]).max() < 0.01
    assert (fill_depth(np.full((4, 4), np.nan, np.float32)) == 0).all()
