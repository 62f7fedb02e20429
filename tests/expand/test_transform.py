"""The affine maps: signs, composition, pixel-centre scaling, borders, grasps and cameras."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graspdata.expand.transform import move_camera, pad_crop, rotation, scaling, shrink
from graspdata.render import apply, compose, footprint, inside, move_grasps, warp
from graspdata.sample import Grasps


def test_positive_rotation_is_counter_clockwise_on_screen():
    m = rotation(90, (10.0, 10.0))
    right = apply(m, np.array([[11.0, 10.0]]))
    assert np.allclose(right, [[10.0, 9.0]])  # +u turns to -v (up on screen)


def test_rotating_a_rectangle_adds_the_angle_to_theta():
    g = Grasps.from_params(np.array([[50.0, 40.0, np.deg2rad(10), 30, 8]]), [True])
    for a in (5.0, 95.0, 200.0, 355.0):
        moved = move_grasps(g, rotation(a, (50.0, 40.0)))
        assert moved.angle_bin[0] == round(10 + a) % 180
        assert np.allclose(moved.params[0, [0, 1, 3, 4]], [50, 40, 30, 8], atol=1e-4)


def test_rotation_lands_the_centre_on_target_and_scales():
    m = rotation(33, (5.0, 7.0), scale=2.0, to=(55.5, 55.5))
    assert np.allclose(apply(m, np.array([5.0, 7.0])), [55.5, 55.5])
    assert np.isclose(np.linalg.det(m[:, :2]), 4.0)


def test_compose_applies_first_then_second():
    a, b = rotation(20, (3.0, 4.0), scale=1.5), scaling(0.5, 2.0, (7, 1))
    p = np.array([[12.0, -3.0], [0.0, 8.0]])
    assert np.allclose(apply(compose(b, a), p), apply(b, apply(a, p)))


def test_scaling_matches_cv2_resize_pixel_centres():
    img = np.zeros((40, 60), np.float32)
    img[10, 20] = 1.0
    small = cv2.resize(img, (30, 20), interpolation=cv2.INTER_LINEAR)
    big = cv2.resize(img, (120, 80), interpolation=cv2.INTER_LINEAR)
    for out, s in ((small, 0.5), (big, 2.0)):
        v, u = np.unravel_index(np.argmax(out), out.shape)
        m = cv2.moments(out * (out > out.max() / 2))
        centroid = (m["m10"] / m["m00"], m["m01"] / m["m00"])
        assert np.allclose(apply(scaling(s, s), np.array([20.0, 10.0])), centroid, atol=0.3), (u, v)


def test_pad_crop_uses_each_fields_border():
    depth = np.arange(12, dtype=np.float32).reshape(3, 4)
    out = pad_crop("depth", depth, (-1, -1), (3, 3))
    assert np.isnan(out[0]).all() and np.isnan(out[:, 0]).all() and out[1, 1] == 0
    filled = pad_crop("depth_filled", depth, (2, 1), (4, 4))
    assert filled[3, 3] == depth[2, 3] and np.isfinite(filled).all()
    assert pad_crop("rgb", np.ones((3, 4, 3), np.uint8), (10, 10), (2, 2)).sum() == 0


def test_warp_keeps_holes_sharp_and_fills_depth_filled_outside():
    depth = np.full((20, 20), 0.5, np.float32)
    depth[8:12, 8:12] = np.nan
    m = rotation(45, (9.5, 9.5))
    raw = warp("depth", depth, m, (20, 20))
    filled = warp("depth_filled", np.nan_to_num(depth, nan=0.5), m, (20, 20))
    assert np.isnan(raw[0, 0]) and np.isnan(raw[9, 9])
    assert set(np.unique(raw[np.isfinite(raw)])) == {np.float32(0.5)}  # nearest: no invented depth
    assert np.isfinite(filled).all()
    mask = warp("instance_mask", np.full((20, 20), 3, np.uint16), m, (20, 20))
    assert set(np.unique(mask)) == {0, 3}


def test_inside_checks_all_corners():
    g = Grasps.from_params(np.array([[10.0, 10, 0, 10, 4], [2.0, 10, 0, 10, 4]]), [True, True])
    assert inside(g, (20, 20)).tolist() == [True, False]


@pytest.mark.parametrize("angle,scale", [(0.0, 1.0), (37.0, 0.6), (-120.0, 2.4)])
def test_moved_camera_projects_world_points_to_the_moved_pixels(angle, scale):
    rng = np.random.default_rng(3)
    K = np.array([[510.0, 0.0, 318.0], [0.0, 505.0, 241.0], [0, 0, 1]])
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.array([0.2, 0.4, -0.3]))[0]
    pose[:3, 3] = (0.3, 0.1, -0.5)
    m = compose(scaling(0.7, 0.7, (40, 12)), rotation(angle, (300.0, 250.0), scale=scale, to=(56, 56)))
    k2, pose2 = move_camera(K, pose, m)
    cam = np.column_stack([rng.uniform(-0.2, 0.2, (8, 2)), rng.uniform(0.5, 1.5, 8)])
    world = (pose[:3, :3] @ cam.T).T + pose[:3, 3]

    def project(k, p):
        c = (np.linalg.inv(p) @ np.column_stack([world, np.ones(8)]).T)[:3]
        uvw = k @ c
        return (uvw[:2] / uvw[2]).T, c[2]

    before, z = project(K, pose)
    after, z2 = project(k2.astype(np.float64), pose2.astype(np.float64))
    assert np.allclose(after, apply(m, before), atol=1e-2)
    assert np.allclose(z, z2, atol=1e-5)  # camera_z depth is unchanged by an image rotation


def test_unknown_camera_stays_unknown():
    k, pose = move_camera(None, None, rotation(10, (0.0, 0.0)))
    assert np.isnan(k).all() and np.isnan(pose).all()
    k, pose = move_camera(np.eye(3), None, rotation(10, (0.0, 0.0)))
    assert np.isfinite(k).all() and np.isnan(pose).all()


@pytest.mark.parametrize("name", ["rgb", "depth", "depth_filled", "instance_mask"])
def test_warping_the_footprint_equals_warping_the_whole_base(name):
    rng = np.random.default_rng(5)
    base = {
        "rgb": rng.integers(0, 255, (90, 120, 3), dtype=np.uint8),
        "depth": np.where(rng.random((90, 120)) < 0.1, np.nan, rng.random((90, 120))).astype(np.float32),
        "depth_filled": rng.random((90, 120)).astype(np.float32),
        "instance_mask": rng.integers(0, 4, (90, 120), dtype=np.uint16),
    }[name]
    for _ in range(40):
        centre = (rng.uniform(-10, 130), rng.uniform(-10, 100))
        m = rotation(rng.uniform(0, 360), centre, scale=rng.uniform(0.3, 3), to=(15.5, 15.5))
        rows, cols, shifted = footprint(m, (32, 32), base.shape[:2])
        whole = warp(name, base, m, (32, 32))
        part = warp(name, np.ascontiguousarray(base[rows, cols]), shifted, (32, 32))
        if name in ("rgb", "depth_filled"):  # linear: equal up to OpenCV's fixed-point rounding
            assert np.abs(whole.astype(np.float64) - part).max() <= (1 if name == "rgb" else 1e-5)
        else:
            assert np.array_equal(whole, part, equal_nan=True)


@pytest.mark.parametrize("name", ["depth", "instance_mask"])
def test_shrink_picks_the_source_pixel_under_each_output_centre(name):
    """Nearest down-sampling by 3 takes the middle source pixel of each 3x3 block, as rgb's INTER_AREA does."""
    dtype = np.float32 if name == "depth" else np.uint16
    image = np.tile(np.arange(12, dtype=dtype), (6, 1))  # value = column
    small = shrink(name, image, (2, 4))
    assert small[0].tolist() == [1, 4, 7, 10]
    centres = apply(scaling(1 / 3, 1 / 3), np.array([[1.0, 1.0], [4.0, 1.0]]))
    assert np.allclose(centres, [[0, 0], [1, 0]])
