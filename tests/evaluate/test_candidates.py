"""The cascade's candidates (Q-Net peaks x Y-Net modes) and the depth-image finger check that picks among them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from evaluate.cascade import Cascade, CascadeOptions, DetectedObject, angle_modes, window_mass
from evaluate.grasps import (
    CLEARANCE,
    FINGER_THICKNESS,
    MARGIN,
    PALM,
    PlanarGrasp,
    complete,
    fingers_clear,
    footprints,
    pixels_per_metre,
)
from graspdata.masks import min_area_rect
from graspdata.sim.gripper import FINGER_WIDTH
from train.bundle import Bundle

pytestmark = pytest.mark.usefixtures("one_thread")

FOCAL, TABLE, TOP = 500.0, 0.70, 0.62  # px; camera_z of the table and of the bar's flat top


def _bar_scene() -> tuple[np.ndarray, np.ndarray]:
    """A 40 x 16 px bar (long along u) on a table; depth in metres."""
    mask = np.zeros((120, 160), bool)
    mask[52:68, 60:100] = True
    return mask, np.where(mask, TOP, TABLE).astype(np.float32)


def _grasp(theta: float, mask: np.ndarray, depth: np.ndarray) -> PlanarGrasp:
    return complete(79.5, 59.5, theta, mask, depth, FOCAL)


def test_fingers_beside_a_lone_object_are_clear():
    mask, depth = _bar_scene()
    assert fingers_clear(_grasp(np.pi / 2, mask, depth), depth, FOCAL)
    assert fingers_clear(_grasp(0.0, mask, depth), depth, FOCAL)


def test_a_block_under_one_finger_stops_the_grasp_and_only_that_one():
    mask, depth = _bar_scene()
    across = _grasp(np.pi / 2, mask, depth)  # closes along v: the fingers come down above and below the bar
    blocked = depth.copy()
    blocked[30:52, 70:90] = TOP - 0.03  # a taller object touching the bar's upper side
    assert not fingers_clear(across, blocked, FOCAL)
    along = _grasp(0.0, mask, blocked)  # closes along u: the fingers land left and right, on the table
    assert fingers_clear(along, blocked, FOCAL)
    low = depth.copy()
    low[30:52, 70:90] = across.depth + CLEARANCE / 2  # below the fingertips: no obstacle
    assert fingers_clear(across, low, FOCAL)


def test_missing_depth_is_ignored_and_without_a_camera_the_jaw_gives_the_scale():
    mask, depth = _bar_scene()
    holes = depth.copy()
    holes[30:52, 70:90] = np.nan
    grasp = _grasp(np.pi / 2, mask, depth)
    assert fingers_clear(grasp, holes, FOCAL)
    blocked = depth.copy()
    blocked[30:52, 70:90] = TOP - 0.03
    assert not fingers_clear(grasp, blocked, FOCAL)
    # no K: the jaw (the finger's width in pixels) sets the scale, so the same obstacle blocks the same grasp
    assert pixels_per_metre(grasp, None) == pytest.approx(pixels_per_metre(grasp, FOCAL), rel=0.05)
    assert not fingers_clear(grasp, blocked, None)
    assert fingers_clear(grasp, holes, None)


def test_footprints_are_the_fingers_outside_the_opening_and_the_palm_above():
    mask, depth = _bar_scene()
    grasp = _grasp(0.0, mask, depth)
    per_m = FOCAL / grasp.depth
    *fingers, (palm, lift) = footprints(grasp, FOCAL)
    for side, (points, finger_lift) in zip((1, -1), fingers, strict=True):
        along = (points[:, 0] - grasp.u) * side
        assert finger_lift == 0.0
        assert along.min() == pytest.approx((grasp.opening_m / 2 - MARGIN) * per_m)
        assert along.max() == pytest.approx((grasp.opening_m / 2 + FINGER_THICKNESS + MARGIN) * per_m)
        assert np.ptp(points[:, 1]) == pytest.approx((FINGER_WIDTH + 2 * MARGIN) * per_m)
    assert lift == PALM[2]
    assert np.ptp(palm[:, 0]) == pytest.approx((PALM[0] + 2 * MARGIN) * per_m)
    assert np.ptp(palm[:, 1]) == pytest.approx((PALM[1] + 2 * MARGIN) * per_m)


def test_something_tall_beside_the_fingers_stops_the_palm():
    mask, depth = _bar_scene()
    grasp = _grasp(0.0, mask, depth)  # fingers 3.6-4.9 cm left and right of the centre, the palm to 5.8 cm
    beside = (slice(50, 70), slice(119, 125))  # 5.1-5.8 cm right of the centre: under the palm only
    tall, short = depth.copy(), depth.copy()
    tall[beside] = grasp.depth - PALM[2] - 2 * CLEARANCE  # reaches above the palm's lower face
    short[beside] = grasp.depth - PALM[2] + 2 * CLEARANCE  # stays below it
    assert not fingers_clear(grasp, tall, FOCAL)
    assert fingers_clear(grasp, short, FOCAL)


def _brute_modes(probs: np.ndarray, count: int, spacing: int, window: int) -> list[tuple[int, float]]:
    n, chosen = len(probs), []
    for k in np.argsort(-probs, kind="stable"):
        if all(min(abs(k - c), n - abs(k - c)) >= spacing for c, _ in chosen):
            mass = sum(probs[(k + s) % n] for s in range(-window, window + 1))
            chosen.append((int(k), float(mass)))
        if len(chosen) == count:
            break
    return chosen


@pytest.mark.parametrize("seed", range(5))
def test_angle_modes_are_the_likeliest_bins_apart_with_their_mass(seed):
    probs = np.random.default_rng(seed).dirichlet(np.full(180, 0.3))
    got = angle_modes(probs, 3, spacing=15, window=7)
    want = _brute_modes(probs, 3, 15, 7)
    assert [round(np.rad2deg(t)) for t, _ in got] == [k for k, _ in want]
    assert [m for _, m in got] == pytest.approx([m for _, m in want])


def test_a_batch_of_masses_is_each_row_s_own():
    probs = np.random.default_rng(0).dirichlet(np.full(180, 0.3), size=6).astype(np.float32)
    batch = window_mass(probs)
    for row, mass in zip(probs, batch, strict=True):
        assert np.array_equal(mass, window_mass(row))
        assert angle_modes(row, 3, mass=mass) == angle_modes(row, 3)


def test_angle_modes_wrap_around_180_degrees():
    probs = np.full(180, 1e-4)
    probs[[179, 2, 90]] = (0.5, 0.3, 0.2)  # 179 and 2 are 3 bins apart across 0
    got = angle_modes(probs / probs.sum(), 2, spacing=15, window=7)
    assert [round(np.rad2deg(t)) for t, _ in got] == [179, 90]
    assert got[0][1] > 0.75  # the mass around 179 holds bin 2 too


@pytest.fixture
def bar_cascade(tiny) -> Cascade:
    return Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle"))


def _bar_object() -> tuple[DetectedObject, np.ndarray, np.ndarray]:
    mask, depth = _bar_scene()
    blocked = depth.copy()
    blocked[30:52, 70:90] = TOP - 0.03
    return DetectedObject(mask, min_area_rect(mask), 1.0), depth, blocked


def test_the_best_candidate_whose_fingers_are_clear_is_chosen(bar_cascade):
    obj, _, blocked = _bar_object()
    points = [(79.5, 59.5, 0.8, np.nan)]
    options = [[(np.pi / 2, 0.6), (0.0, 0.3)]]  # across the bar is likelier, but a block is in the way
    g = bar_cascade.choose(obj, points, options, blocked, FOCAL)
    assert g.theta == 0.0 and g.extra["clear"] and g.extra["tried"] == 2 and g.quality == 0.8


def test_without_the_check_or_a_clear_candidate_the_likeliest_is_kept(tiny):
    obj, _, blocked = _bar_object()
    points = [(79.5, 59.5, 0.8, np.nan)]
    unchecked = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle", collision_check=False))
    g = unchecked.choose(obj, points, [[(np.pi / 2, 0.6), (0.0, 0.3)]], blocked, FOCAL)
    assert g.theta == pytest.approx(np.pi / 2) and not g.extra["clear"] and g.extra["tried"] == 1
    checked = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle"))
    g = checked.choose(obj, points, [[(np.pi / 2, 0.6), (np.pi / 2 + 0.05, 0.3)]], blocked, FOCAL)
    assert g.theta == pytest.approx(np.pi / 2) and not g.extra["clear"] and g.extra["tried"] == 1


def test_candidates_rank_by_q_times_the_angles_mass(bar_cascade):
    obj, depth, _ = _bar_object()
    points = [(79.5, 59.5, 0.5, np.nan), (70.5, 59.5, 0.9, np.nan)]
    options = [[(0.0, 0.9)], [(np.pi / 2, 0.4)]]  # 0.45 against 0.36
    g = bar_cascade.choose(obj, points, options, depth, FOCAL)
    assert g.theta == 0.0 and g.quality == 0.5 and g.extra["tried"] == 1


def test_q_net_peaks_are_spaced_and_the_first_is_the_best_point(tiny):
    from tests.evaluate.test_cascade import _scene

    scene = _scene()
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle", points_per_object=4))
    with torch.no_grad():
        objects = cascade.objects(scene.rgb, scene.depth, scene.mask)
        found = cascade.point_candidates(scene.depth, objects)
        assert [c[0] for c in found] == cascade.points(scene.depth, objects)
    spacing = cascade.options.peak_spacing
    for k, points in enumerate(found):
        assert 1 <= len(points) <= 4
        _, matrix = cascade.heatmaps[k]
        crop = [matrix @ np.array([u, v, 1.0]) for u, v, *_ in points]
        for i in range(len(crop)):
            for j in range(i):
                assert np.hypot(*(crop[i] - crop[j])) >= spacing - 1.5  # rounding of both to pixels


def test_clear_grasps_come_before_blocked_ones(tiny, monkeypatch):
    import evaluate.cascade as cascade_module
    from tests.evaluate.test_cascade import _scene

    scene = _scene()
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle"))
    first = cascade(scene.rgb, scene.depth, K=scene.K, instance_mask=scene.mask)[0]
    best = scene.mask[round(first.v), round(first.u)]
    near = np.ones((7, 7), np.uint8)
    blocked = cv2.dilate((scene.mask == best).astype(np.uint8), near) > 0

    def clear(g, depth, focal):
        return not blocked[round(g.v), round(g.u)]

    monkeypatch.setattr(cascade_module, "fingers_clear", clear)
    again = cascade(scene.rgb, scene.depth, K=scene.K, instance_mask=scene.mask)
    assert [g.extra["clear"] for g in again] == [True, False]
    assert again[1].extra["object"] == first.extra["object"] and again[1].quality > again[0].quality - 1


def test_a_region_cuts_every_detection_to_the_selected_object(tiny):
    from tests.evaluate.test_cascade import _scene

    scene = _scene()
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle"))
    region = np.zeros(scene.mask.shape, bool)
    region[:, 95:] = True  # the bar's right half; the disc lies outside
    grasps = cascade(scene.rgb, scene.depth, K=scene.K, instance_mask=scene.mask, region=region)
    assert len(cascade.detected) == 1 and len(grasps) == 1
    assert np.array_equal(cascade.detected[0].mask, (scene.mask == 2) & region)
    assert grasps[0].u >= 95 - 1
