import numpy as np
import pytest

from graspdata.geometry import angle_bin
from graspdata.labels import NO_ANGLE, fill_depth, label_maps
from graspdata.sample import Grasps
from tests.core.pixel_rule import inside, random_rects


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


def brute_force_maps(params: np.ndarray, size: tuple[int, int], mode: str):
    """The label maps by the documented rule, pixel by pixel from the parameters (tests/core/pixel_rule.py)."""
    quality, angle, width = (
        np.zeros(size, np.uint8),
        np.full(size, NO_ANGLE, np.uint8),
        np.zeros(size, np.float16),
    )
    for p in params:
        drawn = p.copy()
        drawn[3] /= 3 if mode == "center-third" else 1
        covered = inside(drawn, size)
        quality[covered] = 1
        angle[covered] = round(np.degrees(p[2])) % 180
        width[covered] = p[3]
    return quality, angle, width


@pytest.mark.parametrize("mode", ["full", "center-third"])
def test_maps_follow_the_pixel_centre_rule(mode):
    """Random rotated rectangles, thin jaws, boundary ties and the image border: the rule, exactly."""
    size = (60, 80)
    rng = np.random.default_rng(3)
    for _ in range(60):
        params = random_rects(rng, 5, size)
        got = label_maps(params, np.ones(5, bool), size, mode)
        for name, a, b in zip(
            ("quality", "angle", "width"), got, brute_force_maps(params, size, mode), strict=True
        ):
            assert np.array_equal(a, b), (name, params)


def test_thin_jaw_draws_only_centres_it_covers():
    size = (80, 100)
    between_rows = np.array([[50, 40.25, 0.0, 20, 0.4]])  # v in [40.05, 40.45]: no pixel centre
    assert label_maps(between_rows, [True], size)[0].sum() == 0
    one_row = np.array([[50, 40.25, 0.0, 20, 0.6]])  # v in [39.95, 40.55]: row 40, u 40..60
    q = label_maps(one_row, [True], size)[0]
    assert q.sum() == 21 and q[40, 40:61].all()


def test_angle_map_and_angle_bin_agree_near_half_degrees():
    """The /samples/angle map and /grasps/angle_bin are one computation, even for float32 thetas at x.5 deg."""
    rng = np.random.default_rng(4)
    theta = np.deg2rad(np.arange(180) + 0.5 + rng.uniform(-2e-5, 2e-5, 180))
    params = np.column_stack(
        [np.full(180, 20.0), np.full(180, 20.0), theta, np.full(180, 8.0), np.full(180, 4.0)]
    )
    grasps = Grasps.from_params(params, np.ones(180, bool))
    for i in range(180):
        _, angle, _ = label_maps(grasps.params[i : i + 1], [True], (40, 40))
        assert angle[20, 20] == grasps.angle_bin[i] == angle_bin(float(grasps.params[i, 2]))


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
