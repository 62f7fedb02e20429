"""Random camera views: every draw within its ranges, exact intrinsics and pose, the objects' disc in view."""

import numpy as np
import pytest

from graspdata.sim.camera import CameraConfig
from graspdata.sim.viewpoint import ViewConfig, draw_view, sees_disc

BASE = CameraConfig(width=160, height=120)


def test_drawn_cameras_stay_within_their_ranges_and_see_the_objects():
    config = ViewConfig()
    rng = np.random.default_rng(0)
    yaws, azimuths = [], []
    for _ in range(200):
        view, camera = draw_view(rng, BASE, config)
        axis, eye = camera.pose[:3, 2], camera.pose[:3, 3]
        tilt = np.degrees(np.arccos(-axis[2]))
        hfov = np.degrees(2 * np.arctan(BASE.width / 2 / camera.K[0, 0]))
        offset = camera.K[:2, 2] - [BASE.width / 2 - 0.5, BASE.height / 2 - 0.5]
        assert config.height[0] <= eye[2] <= config.height[1] and eye[2] == pytest.approx(view.height)
        assert tilt <= config.max_tilt_deg + 1e-6 and tilt == pytest.approx(view.tilt, abs=1e-6)
        assert config.hfov_deg[0] <= hfov <= config.hfov_deg[1] and hfov == pytest.approx(view.hfov)
        assert np.abs(offset).max() <= config.principal_px and camera.K[0, 0] == camera.K[1, 1]
        assert camera.size == (BASE.height, BASE.width) and sees_disc(camera, config.view_radius)
        target = eye + axis * (eye[2] / -axis[2])  # where the optical axis meets the table
        assert np.hypot(*target[:2]) <= config.aim_m + 1e-9
        assert np.allclose(camera.pose[:3, :3].T @ camera.pose[:3, :3], np.eye(3))
        yaws.append(view.yaw)
        azimuths.append(view.azimuth)
    assert np.ptp(yaws) > 300 and np.ptp(azimuths) > 300  # any yaw, tilt toward any side


def test_a_drawn_camera_projects_the_table_centre_near_its_principal_point():
    _, camera = draw_view(np.random.default_rng(1), BASE, ViewConfig(aim_m=0.0))
    u, v, z = camera.project(np.zeros(3))
    assert np.allclose([u, v], camera.K[:2, 2], atol=1e-6) and z > 0


def test_ranges_that_cannot_see_the_objects_are_refused():
    with pytest.raises(ValueError, match="no camera"):
        draw_view(np.random.default_rng(0), BASE, ViewConfig(height=(0.2, 0.25), hfov_deg=(20, 25)))
