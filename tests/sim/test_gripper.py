import numpy as np
import pytest

from graspdata.sim.gripper import STROKE, Gripper
from graspdata.sim.objects import create_box


def top_down(x_axis, position) -> np.ndarray:
    """A gripper pose approaching straight down with closing axis `x_axis`."""
    x = np.asarray(x_axis, dtype=float)
    z = np.array([0.0, 0.0, -1.0])
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    pose[:3, 3] = position
    return pose


@pytest.fixture
def box_scene(world):
    """A 5 x 12 x 5 cm box on the table: its short side fits the 85 mm stroke, its long side does not."""
    world.reset()
    box = create_box(world, (0.05, 0.12, 0.05), (0, 0, 0.025))
    world.step(60)
    gripper = Gripper(world)
    gripper.snapshot()
    return gripper, box


def test_box_grasped_across_its_short_side_is_lifted(box_scene):
    gripper, box = box_scene
    outcome = gripper.trial(top_down((1, 0, 0), (0, 0, 0.03)), STROKE)
    assert outcome.success and outcome.reason == "success" and outcome.body == box


def test_box_grasped_across_a_side_wider_than_the_stroke_fails(box_scene):
    gripper, _ = box_scene
    outcome = gripper.trial(top_down((0, 1, 0), (0, 0, 0.03)), STROKE)
    assert not outcome.success and outcome.reason == "collision"


def test_closing_on_air_grasps_nothing_and_a_heavy_box_slips(world):
    world.reset()
    create_box(world, (0.05, 0.05, 0.05), (0, 0, 0.025), mass=10.0)
    world.step(60)
    gripper = Gripper(world)
    gripper.snapshot()
    assert gripper.trial(top_down((1, 0, 0), (0.2, 0.0, 0.03)), STROKE).reason == "nothing_grasped"
    assert gripper.trial(top_down((1, 0, 0), (0.0, 0.0, 0.03)), STROKE).reason == "slipped"


def test_trials_restore_the_scene_so_their_order_does_not_matter(box_scene):
    gripper, box = box_scene
    start = gripper.world.pose(box)
    poses = [top_down((np.cos(a), np.sin(a), 0), (0.004, -0.01, 0.03)) for a in np.linspace(0, 1.2, 4)]
    first = [gripper.trial(p, 0.07) for p in poses]
    again = [gripper.trial(p, 0.07) for p in reversed(poses)][::-1]
    assert first == again
    assert len({o.reason for o in first}) > 1  # a mix of outcomes, not one repeated
    gripper.world.bc.restoreState(gripper.state)
    assert all(np.allclose(a, b) for a, b in zip(start, gripper.world.pose(box), strict=True))
