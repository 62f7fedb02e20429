"""The ArUco marker plate on the gripper: its texture, where it sits and where the camera sees its corners."""

import cv2
import numpy as np
import pytest

from graspdata.sim import marker
from graspdata.sim.camera import Camera, CameraConfig, look_at
from graspdata.sim.gripper import quaternion
from graspdata.sim.world import World


def detector() -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(marker.dictionary(), params)


def facing(camera: Camera, centre, tilt_deg: float, spin_deg: float) -> np.ndarray:
    """A gripper pose whose marker sits at `centre`, turned toward the camera, tilted and spun."""
    toward = look_at(centre, camera.pose[:3, 3])  # z toward the camera
    tilt = cv2.Rodrigues(np.array([np.deg2rad(tilt_deg), 0.0, np.deg2rad(spin_deg)]))[0]
    pose = np.eye(4)
    pose[:3, :3] = toward[:3, :3] @ tilt
    pose[:3, 3] = centre
    return pose @ np.linalg.inv(marker.MOUNT)


def test_the_texture_is_the_marker_with_a_white_margin():
    image = marker.texture()
    ids = detector().detectMarkers(image)[1]
    assert ids.ravel().tolist() == [marker.MARKER_ID]
    module = image.shape[0] // 8
    assert image.shape == (8 * module, 8 * module)
    assert (image[:module] == 255).all() and (image[module, module:-module] == 0).all()


def test_the_plate_rides_on_the_back_of_the_palm(world):
    world.reset()
    rig = marker.MarkerRig(world)
    camera = Camera.from_config(CameraConfig())
    gripper = facing(camera, (0.03, -0.02, 0.3), 20.0, 30.0)
    rig.place(gripper)
    position, orientation = world.pose(rig.plate)
    plate = marker.marker_pose(gripper)
    assert np.allclose(position, plate[:3, 3]) and np.allclose(
        np.abs(orientation @ quaternion(plate[:3, :3])), 1
    )
    assert np.allclose(world.pose(rig.gripper)[0], gripper[:3, 3])
    # the plate faces away from the fingers, just behind the palm
    assert np.allclose(plate[:3, 2], -gripper[:3, 2])
    assert np.linalg.norm(plate[:3, 3] - gripper[:3, 3]) == pytest.approx(marker.PALM_BACK + marker.THICKNESS)


@pytest.mark.parametrize("renderer", ["auto", "tiny"])
def test_the_camera_sees_the_corners_where_the_marker_pose_puts_them(renderer):
    world = World(renderer)
    rig = marker.MarkerRig(world)
    camera = Camera.from_config(CameraConfig())
    for centre, tilt, spin in (((0.0, 0.0, 0.35), 0.0, 0.0), ((0.06, -0.04, 0.3), 30.0, 120.0)):
        gripper = facing(camera, centre, tilt, spin)
        rig.place(gripper)
        corners, ids, _ = detector().detectMarkers(cv2.cvtColor(camera.render(world).rgb, cv2.COLOR_RGB2GRAY))
        assert ids.ravel().tolist() == [marker.MARKER_ID]
        world_points = (
            marker.object_points() @ marker.marker_pose(gripper)[:3, :3].T
            + marker.marker_pose(gripper)[:3, 3]
        )
        expected = camera.project(world_points)[:, :2]
        assert np.abs(corners[0].reshape(4, 2) - expected).max() < 1.0  # same order, sub-pixel
    world.close()


def test_the_marker_is_drawn_in_a_world_that_reuses_a_client_which_drew_textured_objects(egl, monkeypatch):
    """A closed EGL client is reused after resetSimulation; a texture id from loadTexture then named an earlier
    scene's texture (a capture's duck on the plate, and calibration found no marker after a capture)."""
    import pybullet_data

    from graspdata.sim import world as worlds

    monkeypatch.setattr(worlds, "_IDLE_EGL", [])  # a new client: its first texture is the duck's
    first = World("egl")  # the tiny renderer has no such memory
    camera = Camera.from_config(CameraConfig())
    first.bc.loadURDF(f"{pybullet_data.getDataPath()}/duck_vhacd.urdf", [0, 0, 0.05])
    camera.render(first)
    first.close()
    world = World("egl")  # the same client, reused
    rig = marker.MarkerRig(world)
    rig.place(facing(camera, (0.0, 0.0, 0.35), 0.0, 0.0))
    ids = detector().detectMarkers(cv2.cvtColor(camera.render(world).rgb, cv2.COLOR_RGB2GRAY))[1]
    world.close()
    assert ids is not None and ids.ravel().tolist() == [marker.MARKER_ID]
