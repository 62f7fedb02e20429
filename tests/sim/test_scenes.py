import numpy as np
import pytest

from graspdata.sim import objects, scenes
from graspdata.sim.camera import CameraConfig
from graspdata.sim.capture import CaptureConfig, capture_scene
from graspdata.sim.labels import LabelConfig

TINY = CaptureConfig(camera=CameraConfig(width=80, height=60), labels=LabelConfig(candidates=3))


def test_object_split_is_fixed_by_index_and_disjoint():
    train, test = objects.catalog("train"), objects.catalog("test")
    names = {o.name for o in train} & {o.name for o in test}
    assert not names
    randoms = [o.name for o in test if o.name.startswith("random_urdfs/")]
    assert len(randoms) == 100 and all(n.endswith("0") for n in randoms)
    assert {"duck", "lego", "jenga"} <= {o.name for o in train} and "mug" in {o.name for o in test}
    assert objects.by_name("random_urdfs/042").urdf == "random_urdfs/042/042.urdf"


@pytest.mark.parametrize(
    ("kind", "low", "high"), [("single", 1, 1), ("multiple", 2, 5), ("occluded", 2, 2), ("cluttered", 4, 10)]
)
def test_scene_kinds_hold_the_right_number_of_objects(world, kind, low, high):
    for seed in range(2):
        scene = scenes.build(world, kind, np.random.default_rng(seed))
        assert low <= len(scene.objects) <= high
        for obj in scene.objects:
            pos = world.pose(obj.body)[0]
            assert abs(pos[0]) < scenes.KEEP and abs(pos[1]) < scenes.KEEP and pos[2] > -0.01


def test_multiple_objects_do_not_touch_and_occluded_ones_do(world):
    bc = world.bc
    multiple = [o.body for o in scenes.build(world, "multiple", np.random.default_rng(5)).objects]
    assert not any(bc.getContactPoints(a, b) for a in multiple for b in multiple if a < b)
    base, top = (o.body for o in scenes.build(world, "occluded", np.random.default_rng(5)).objects)
    assert bc.getContactPoints(base, top)


def test_same_seed_reproduces_a_scene_exactly_whatever_ran_before(world):
    config = CaptureConfig(**{**TINY.__dict__, "seed": 11})
    first = capture_scene(world, 3, config).raw
    capture_scene(world, 1, config)  # another scene in between
    again = capture_scene(world, 3, config).raw
    for name in ("rgb", "depth", "mask", "K", "pose", "params", "score", "instance"):
        assert np.array_equal(getattr(first, name), getattr(again, name), equal_nan=True), name
    assert first.objects == again.objects and len(first.objects) >= 4  # index 3 of mixed is cluttered
    other = capture_scene(world, 3, CaptureConfig(**{**TINY.__dict__, "seed": 12})).raw
    assert not np.array_equal(first.rgb, other.rgb)


def test_labels_are_rectangles_on_their_objects_with_outcomes(world):
    captured = capture_scene(
        world, 1, CaptureConfig(camera=CameraConfig(width=160, height=120), labels=LabelConfig(candidates=4))
    )
    raw = captured.raw
    assert len(raw.params) == 4 * len(np.setdiff1d(np.unique(raw.mask), [0]))
    centres = np.rint(raw.params[:, :2]).astype(int)
    on_own_mask = raw.mask[centres[:, 1], centres[:, 0]] == raw.instance
    assert on_own_mask.mean() >= 0.7
    assert ((raw.params[:, 2] >= 0) & (raw.params[:, 2] < np.pi)).all()
    assert (raw.params[:, 3:] > 0).all()
    assert np.array_equal(raw.score, raw.positive.astype(np.float32))
    reasons = {g.reason for g in captured.grasps}
    assert reasons <= {"success", "collision", "nothing_grasped", "slipped"}
