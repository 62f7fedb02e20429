import numpy as np
import pytest

from graspdata.sim import scenes
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.capture import streams
from graspdata.sim.gripper import STROKE, Gripper
from graspdata.sim.labels import LabelConfig, candidates
from graspdata.sim.objects import create_box

# A borderline grasp: candidate 0 of scene 17 of a `single` capture with seed 0, a 320x240 camera and 8
# candidates per object (bench/sim_order.py's settings). With PyBullet's plain restoreState it slipped run
# first after the snapshot and succeeded on a repeat; `bench/sim_order.py --kind single --list` found it
# (run it again and pick another if scenes or labels change).
BORDERLINE_SCENE, BORDERLINE_CANDIDATE = 17, 0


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
    gripper.world.restore(gripper.state)
    assert all(np.allclose(a, b) for a, b in zip(start, gripper.world.pose(box), strict=True))


def test_restore_returns_the_collision_state_too_unlike_restore_state(box_scene):
    gripper, box = box_scene
    world = gripper.world

    def ten_steps_after(restore) -> tuple:
        restore(gripper.state)
        world.step(10)
        return world.bc.getContactPoints(), tuple(world.pose(box)[0])

    reference = ten_steps_after(world.restore)
    gripper.trial(top_down((1, 0, 0), (0, 0, 0.03)), STROKE)  # lifts the box: other contacts than saved
    assert ten_steps_after(world.restore) == reference
    gripper.trial(top_down((1, 0, 0), (0, 0, 0.03)), STROKE)
    assert ten_steps_after(world.bc.restoreState) != reference  # PyBullet's own restore keeps a trace


def borderline(world) -> tuple[Gripper, list, int]:
    """The gripper on the borderline grasp's scene, that scene's candidates and the borderline's index."""
    scene_rng, camera_rng, _, label_rng = streams(0, BORDERLINE_SCENE)
    camera = Camera.from_config(CameraConfig(width=320, height=240), camera_rng)
    scene = scenes.build(world, "single", scene_rng, "train", camera)
    mask = camera.render(world).seg == scene.objects[0].body
    jobs = candidates(mask, camera.render(world).depth, camera, label_rng, LabelConfig(candidates=8))
    gripper = Gripper(world)
    gripper.snapshot()
    return gripper, jobs, BORDERLINE_CANDIDATE


def first_last_twice(gripper: Gripper, jobs: list, k: int) -> list:
    """Outcome and final object position of candidate k run first, last (after the others) and again."""
    body = gripper.world.bodies()[1]
    runs = []
    for others in (False, True, False):
        for i, job in enumerate(jobs):
            if others and i != k:
                gripper.trial(*job)
        runs.append((gripper.trial(*jobs[k]), tuple(gripper.world.pose(body)[0])))
    return runs


def test_a_borderline_grasp_has_one_outcome_run_first_last_or_twice(world):
    gripper, jobs, k = borderline(world)
    runs = first_last_twice(gripper, jobs, k)
    assert runs[0] == runs[1] == runs[2]  # outcome and the object's final position, to the bit
    world.restore = world.bc.restoreState  # PyBullet's plain restore, as trials used before
    try:
        legacy = first_last_twice(*borderline(world))
    finally:
        del world.restore
    assert len({outcome.success for outcome, _ in legacy}) == 2  # the grasp is borderline indeed
