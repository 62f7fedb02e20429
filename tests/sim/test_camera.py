import numpy as np
import pytest

from graspdata.sim.camera import Camera, CameraConfig, DepthNoise, intrinsics
from graspdata.sim.world import World, pybullet

SMALL = CameraConfig(width=320, height=240)


def test_principal_point_uses_pixel_centres():
    K = intrinsics(640, 480, 70.6)
    assert K[0, 2] == 319.5
    assert K[1, 2] == 239.5
    assert K[0, 0] == pytest.approx(320 / np.tan(np.deg2rad(35.3)))


def test_default_camera_looks_down_from_70cm_with_image_up_along_world_y():
    cam = Camera.from_config(CameraConfig())
    assert np.allclose(cam.pose[:3, 3], [0, 0, 0.7])
    assert np.allclose(cam.pose[:3, 2], [0, 0, -1])  # optical axis
    assert np.allclose(cam.pose[:3, 1], [0, -1, 0])  # image down


def test_pixel_world_pixel_round_trip_is_exact_for_a_jittered_camera():
    cam = Camera.from_config(CameraConfig().jittered(), np.random.default_rng(4))
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, 640, 50), rng.uniform(0, 480, 50)
    z = rng.uniform(0.4, 0.9, 50)
    back = cam.project(cam.backproject(u, v, z))
    assert np.abs(back[:, 0] - u).max() < 1e-6
    assert np.abs(back[:, 1] - v).max() < 1e-6
    assert np.allclose(back[:, 2], z)


@pytest.mark.parametrize("renderer", ["auto", "tiny"])
def test_a_rendered_sphere_appears_where_the_camera_model_projects_it(renderer):
    world = World(renderer)
    cam = Camera.from_config(SMALL.jittered(), np.random.default_rng(1))
    u, v = 231.0, 64.0
    centre = cam.backproject(u, v, 0.6)
    shape = world.bc.createVisualShape(pybullet.GEOM_SPHERE, radius=0.02)
    body = world.bc.createMultiBody(0, -1, shape, basePosition=centre.tolist())
    frame = cam.render(world)
    rows, cols = np.nonzero(frame.seg == body)
    world.close()
    assert len(rows) > 100
    assert abs(cols.mean() - u) < 0.5
    assert abs(rows.mean() - v) < 0.5
    assert np.nanmin(frame.depth[rows, cols]) == pytest.approx(0.6 - 0.02, abs=2e-3)


def test_metric_depth_of_the_table_matches_the_ray_plane_intersection(world):
    world.reset()
    cam = Camera.from_config(SMALL.jittered(), np.random.default_rng(2))
    frame = cam.render(world)
    v, u = np.mgrid[0:240, 0:320]
    expected = cam.ray_plane_depth(u, v)
    assert np.abs(frame.depth - expected).max() < 2e-3
    assert (frame.seg == world.table).all()


def test_depth_noise_makes_holes_and_is_reproducible():
    depth = np.full((120, 160), 0.7, np.float32)
    depth[40:80, 50:100] = 0.65
    noise = DepthNoise(blobs=4)
    a = noise.apply(depth, np.random.default_rng(3))
    b = noise.apply(depth, np.random.default_rng(3))
    assert np.array_equal(a, b, equal_nan=True)
    holes = np.isnan(a)
    assert 0 < holes.mean() < 0.3
    assert holes[39:41, 50:100].mean() > 0.2  # the depth edge drops pixels
    valid = ~holes & (depth == 0.7)
    assert 0.0005 < np.std(a[valid] - 0.7) < 0.003
