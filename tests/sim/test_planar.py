import numpy as np
import pytest

from graspdata.geometry import angle_diff
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.planar import planar_to_pose, pose_to_planar


@pytest.fixture
def camera():
    return Camera.from_config(CameraConfig().jittered(), np.random.default_rng(7))


def test_planar_pose_planar_round_trip_is_well_under_half_a_pixel(camera):
    rng = np.random.default_rng(0)
    for _ in range(200):
        u, v = rng.uniform(0, 640), rng.uniform(0, 480)
        depth, theta, opening = rng.uniform(0.5, 0.7), rng.uniform(0, np.pi), rng.uniform(5, 80)
        pose, metric = planar_to_pose(camera, u, v, depth, theta, opening)
        u2, v2, d2, t2, o2 = pose_to_planar(camera, pose, metric)
        assert np.hypot(u2 - u, v2 - v) < 0.5 and np.hypot(u2 - u, v2 - v) < 1e-6
        assert d2 == pytest.approx(depth)
        assert angle_diff(t2, theta) < 1e-9
        assert o2 == pytest.approx(opening)


def test_pose_is_a_rotation_approaching_along_the_optical_axis(camera):
    pose, _ = planar_to_pose(camera, 300, 200, 0.6, 0.4, 30)
    rot = pose[:3, :3]
    assert np.allclose(rot.T @ rot, np.eye(3))
    assert np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(rot[:, 2], camera.pose[:3, 2])


def test_theta_is_counter_clockwise_on_screen_and_opening_is_metric():
    cam = Camera.from_config(CameraConfig())  # image +u = world +x, image up (-v) = world +y
    pose0, metric = planar_to_pose(cam, 319.5, 239.5, 0.6, 0.0, 40.0)
    assert np.allclose(pose0[:3, 0], [1, 0, 0])
    assert metric == pytest.approx(40.0 * 0.6 / cam.K[0, 0])
    pose90, _ = planar_to_pose(cam, 319.5, 239.5, 0.6, np.pi / 2, 40.0)
    assert np.allclose(pose90[:3, 0], [0, 1, 0])  # toward -v, i.e. up on screen
    assert np.allclose(pose0[:3, 3], [0, 0, 0.1])
