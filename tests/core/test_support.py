"""The support fit: a plane with K, a surface over the pixels without, robust to objects, holes and floors."""

import cv2
import numpy as np
import pytest

from graspdata.sim.camera import intrinsics, look_at
from graspdata.support import NoSupport, Support, fit_support, support_height

H, W = 240, 320


def tilted_scene(tilt_deg: float = 12.0, height: float = 0.8, box: float = 0.04):
    """(camera_z depth, K, camera-to-world pose, box mask) of a table z = 0 with a box of `box` m on it."""
    K = intrinsics(W, H, 60.0)
    eye = np.array([np.sin(np.deg2rad(tilt_deg)) * height, 0.0, np.cos(np.deg2rad(tilt_deg)) * height])
    pose = look_at(eye, (0.0, 0.0, 0.0))
    v, u = np.indices((H, W), dtype=np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    world = rays @ pose[:3, :3].T
    t_table = -pose[2, 3] / world[..., 2]
    t_box = (box - pose[2, 3]) / world[..., 2]
    hit = pose[:3, 3] + t_box[..., None] * world
    on_box = (np.abs(hit[..., 0]) < 0.05) & (np.abs(hit[..., 1]) < 0.08)
    depth = np.where(on_box, t_box, t_table)  # camera_z: rays have z = 1 in the camera frame
    return depth.astype(np.float32), K, pose, on_box


def test_plane_with_K_gives_metric_heights():
    depth, K, _, box = tilted_scene()
    support = fit_support(depth, K, "camera_z")
    h = support.height(depth)
    assert support.model == "plane"
    assert np.abs(h[~box]).max() < 1e-4
    assert np.allclose(h[box], 0.04, atol=1e-4)


def test_surface_without_K_fits_the_same_table():
    depth, _, _, box = tilted_scene()
    h = fit_support(depth, None, "camera_z").height(depth)
    assert np.abs(h[~box]).max() < 5e-4
    assert np.all(h[box] > 0.03)  # a depth difference along the ray: the 4 cm box reads about 4 cm


def test_range_from_another_origin_is_in_the_surface_family():
    """Cornell's depth is the range from the robot base, not from the camera: the surface still fits it."""
    depth, K, pose, box = tilted_scene(tilt_deg=25.0, height=1.0)
    v, u = np.indices((H, W), dtype=np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    points = (rays * depth[..., None]) @ pose[:3, :3].T + pose[:3, 3]
    base = pose[:3, 3] + np.array([0.2, 0.1, 0.3])  # the robot base: near the camera, not at it
    rng = np.linalg.norm(points - base, axis=-1).astype(np.float32)
    h = fit_support(rng, None, "range").height(rng)
    assert np.percentile(np.abs(h[~box]), 99) < 5e-4
    assert np.median(h[box]) > 0.02


def test_floor_holes_and_noise_do_not_move_the_fit():
    depth, K, _, box = tilted_scene()
    noisy = depth + np.random.default_rng(0).normal(0, 0.001, depth.shape).astype(np.float32)
    noisy[:, :90] += 0.3  # a floor below the table's edge, 28 % of the image
    noisy[100:140, 200:260] = np.nan  # a hole
    table = ~box & np.isfinite(noisy)
    table[:, :90] = False
    for k in (K, None):
        h = fit_support(noisy, k, "camera_z").height(noisy)
        assert np.percentile(np.abs(h[table]), 95) < 0.003
        assert np.all(h[:, :80] < -0.2)


def test_surface_is_scale_free():
    depth = tilted_scene()[0]
    small = cv2.resize(depth, (W // 2, H // 2), interpolation=cv2.INTER_NEAREST)
    full = fit_support(depth, None).height(depth)
    half = fit_support(small, None).height(small)
    v, u = np.indices(small.shape)
    assert np.abs(half - full[2 * v, 2 * u]).max() < 5e-4
    resized = fit_support(depth, None).resized(small.shape)
    assert np.abs(resized.height(small) - half).max() < 5e-4


def test_height_at_crop_coordinates_matches_the_image():
    depth, K, _, box = tilted_scene()
    u, v = np.array([10.5, 160.0, 300.25, 40.0]), np.array([20.0, 120.5, 230.0, 200.75])
    rows, cols = v.round().astype(int), u.round().astype(int)
    for support in (fit_support(depth, K), fit_support(depth, None)):
        at = support.height(depth[rows, cols], u, v)
        assert np.allclose(at, support.height(depth)[rows, cols], atol=1e-3)
        table = ~box[rows, cols]
        assert np.allclose(support.support_depth(u, v)[table], depth[rows, cols][table], atol=1e-3)


def test_deterministic_and_refuses_empty_depth():
    depth, K, _, _ = tilted_scene()
    assert fit_support(depth, None) == fit_support(depth, None)
    assert isinstance(fit_support(depth, K), Support)
    with pytest.raises(NoSupport):
        fit_support(np.full((H, W), np.nan, np.float32))
    assert support_height(depth, K).shape == depth.shape


def test_a_resized_plane_support_equals_the_fit_of_the_resized_image():
    depth, K, _, _ = tilted_scene()
    small = cv2.resize(depth, (W // 2, H // 2), interpolation=cv2.INTER_NEAREST_EXACT)
    K2 = K.copy()
    K2[:2] *= 0.5
    K2[:2, 2] = (K[:2, 2] + 0.5) * 0.5 - 0.5
    direct = fit_support(small, K2).height(small)
    moved = fit_support(depth, K).resized(small.shape).height(small)
    assert np.abs(direct - moved).max() < 1e-3
