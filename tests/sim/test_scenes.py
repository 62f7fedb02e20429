import numpy as np
import pytest

from graspdata.sim import objects, scenes
from graspdata.sim.camera import Camera, CameraConfig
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


def test_the_catalogue_leaves_out_exactly_the_objects_whose_meshes_are_not_finite():
    """Scans every random_urdfs mesh: a mesh with a NaN or infinite vertex has no usable collision shape."""
    import pathlib

    import pybullet_data

    root = pathlib.Path(pybullet_data.getDataPath()) / "random_urdfs"
    broken = set()
    for i in range(objects.RANDOM_URDFS):
        for mesh in (root / f"{i:03d}").glob("*.obj"):
            rows = [
                line.split()[1:4]
                for line in mesh.read_text(errors="replace").splitlines()
                if line.startswith("v ")
            ]
            if not rows or not np.isfinite(np.array(rows, dtype=float)).all():
                broken.add(i)
    assert broken == set(objects.BROKEN) == {168}
    names = {spec.name for split in objects.SPLITS for spec in objects.catalog(split)}
    assert "random_urdfs/168" not in names and len(names) == objects.RANDOM_URDFS - 1 + len(objects.NAMED)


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


def test_multiple_objects_do_not_touch(world):
    bc = world.bc
    multiple = [o.body for o in scenes.build(world, "multiple", np.random.default_rng(5)).objects]
    assert not any(bc.getContactPoints(a, b) for a in multiple for b in multiple if a < b)


def test_occluded_scenes_hide_part_of_their_target_reproducibly(world):
    view = Camera.from_config(CameraConfig().jittered(), np.random.default_rng(2))
    scene = scenes.build(world, "occluded", np.random.default_rng(5), camera=view)
    (target, top), measured = (o.body for o in scene.objects), scene.visible
    assert scene.target == 1 and scenes.hides(scene) and 0.3 <= measured <= 0.8
    assert world.bc.getContactPoints(target, top)  # set down on the target, not hovering
    assert scenes.visible_fraction(world, view.resized(scenes.MEASURE_WIDTH), target, [top]) == measured
    poses = [world.pose(o.body) for o in scene.objects]
    again = scenes.build(world, "occluded", np.random.default_rng(5), camera=view)
    assert again.visible == measured and [o.name for o in again.objects] == [o.name for o in scene.objects]
    for (p, q), o in zip(poses, again.objects, strict=True):
        assert np.array_equal(p, world.pose(o.body)[0]) and np.array_equal(q, world.pose(o.body)[1])


def test_visible_fraction_of_a_box_half_under_another(world):
    world.reset()
    target = objects.create_box(world, (0.04, 0.04, 0.02), (0.0, 0.0, 0.01), mass=0)
    lid = objects.create_box(world, (0.04, 0.08, 0.01), (0.02, 0.0, 0.1), mass=0)  # over the +x half
    camera = Camera.from_config(CameraConfig(width=320, height=240))
    assert scenes.visible_fraction(world, camera, target, []) == 1.0
    assert scenes.visible_fraction(world, camera, target, [lid]) == pytest.approx(0.5, abs=0.05)
    assert np.allclose(world.pose(lid)[0], (0.02, 0.0, 0.1))  # put back where it was


def test_an_occluded_scene_out_of_range_is_reported_with_its_measure(world, monkeypatch):
    monkeypatch.setattr(scenes, "COVERED", (0.999, 1.0))  # no placement can hide all of the target
    monkeypatch.setattr(scenes, "TARGETS", 1)
    monkeypatch.setattr(scenes, "OCCLUDERS", 2)
    with pytest.warns(RuntimeWarning, match="occluded scene: no placement in 2 tries"):
        scene = scenes.build(world, "occluded", np.random.default_rng(0))
    assert not scenes.hides(scene) and 0.0 < scene.visible <= 1.0


def test_the_scene_record_holds_the_target_and_its_visible_fraction(world):
    config = CaptureConfig(**{**TINY.__dict__, "kind": "mixed"})
    single, occluded = (capture_scene(world, i, config).raw.scene for i in (0, 2))
    assert single["kind"] == "single" and single["target"] is None and single["visible"] is None
    assert occluded["kind"] == "occluded" and occluded["target"] == 1
    assert 0.3 <= occluded["visible"] <= 0.8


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


def test_the_measuring_view_is_the_camera_at_another_resolution():
    camera = Camera.from_config(CameraConfig(width=64, height=48).jittered(), np.random.default_rng(3))
    view = camera.resized(scenes.MEASURE_WIDTH)
    point = camera.backproject(40.0, 12.0, 0.6)
    u, v, z = view.project(point)
    scale = scenes.MEASURE_WIDTH / 64
    assert (view.width, view.height) == (320, 240) and np.array_equal(view.pose, camera.pose)
    assert u == pytest.approx((40.0 + 0.5) * scale - 0.5) and v == pytest.approx((12.0 + 0.5) * scale - 0.5)
    assert z == pytest.approx(0.6)
