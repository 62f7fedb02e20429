"""Domain randomisation in captures: each component changes what it should and nothing else, reproducibly."""

import json

import numpy as np
import pytest

from graspdata.cli import main
from graspdata.sim.appearance import AppearanceConfig
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.capture import CaptureConfig, capture_scene
from graspdata.sim.labels import LabelConfig
from graspdata.sim.randomize import COMPONENTS, Randomization
from graspdata.sim.world import World

SMALL = CameraConfig(width=160, height=120)
SHEETS = AppearanceConfig(patches=(2, 2))  # every scene gets two sheets of paper


def capture(world, components, index=0, seed=2, camera=SMALL, candidates=3, **ranges):
    config = CaptureConfig(
        kind="multiple",
        seed=seed,
        camera=camera,
        labels=LabelConfig(candidates=candidates),
        randomize=Randomization(components, **ranges),
    )
    return capture_scene(world, index, config).raw


@pytest.fixture(scope="module")
def plain(world):
    return capture(world, ())


def same_labels(a, b) -> bool:
    return all(
        np.array_equal(x, y)
        for x, y in [(a.params, b.params), (a.positive, b.positive), (a.instance, b.instance)]
    )


def same_depth(a, b) -> bool:
    """Equal up to one step of the renderer's 16-bit depth buffer at a few pixels, with the same holes."""
    holes = np.isnan(a)
    close = np.abs(np.where(holes, 0, a - b)) < 2e-4
    return bool(np.array_equal(holes, np.isnan(b)) and close.all() and (a == b).mean() > 0.99)


@pytest.mark.parametrize("component", ["appearance", "lighting"])
def test_appearance_and_lighting_change_the_rgb_and_nothing_else(world, plain, component):
    raw = capture(world, (component,), appearance=SHEETS)
    assert np.abs(raw.rgb.astype(int) - plain.rgb).mean() > 3
    assert np.array_equal(raw.mask, plain.mask) and same_labels(raw, plain)  # the sheets are in no mask
    assert same_depth(raw.depth, plain.depth)
    assert np.array_equal(raw.K, plain.K) and np.array_equal(raw.pose, plain.pose)
    assert set(raw.scene["randomization"]) == {component}
    if component == "appearance":
        assert len(raw.scene["randomization"]["appearance"]["patches"]) == 2


def test_the_depth_component_changes_the_depth_and_nothing_else(world, plain):
    raw = capture(world, ("depth",))
    assert np.array_equal(raw.rgb, plain.rgb) and np.array_equal(raw.mask, plain.mask)
    assert same_labels(raw, plain)
    valid = np.isfinite(raw.depth)
    assert 0 < 1 - valid.mean() < 0.5 and (raw.depth[valid] > 0).all()
    steps = raw.K[0, 0] * 0.075 / raw.depth[valid].astype(np.float64) * 8  # on the 1/8 px disparity grid
    assert np.abs(steps - np.round(steps)).max() < 1e-3
    assert not np.array_equal(raw.depth, plain.depth, equal_nan=True)


def test_the_camera_component_moves_the_view_within_its_ranges(world, plain):
    raw = capture(world, ("camera",))
    view = raw.scene["randomization"]["camera"]
    assert 0.5 <= raw.pose[2, 3] <= 1.5 and raw.pose[2, 3] == pytest.approx(view["height"], abs=1e-4)
    tilt = np.degrees(np.arccos(-raw.pose[2, 2]))
    assert tilt == pytest.approx(view["tilt"], abs=1e-3) and tilt <= 15
    assert not np.array_equal(raw.K, plain.K) and raw.rgb.shape == plain.rgb.shape
    assert view["table_clearance"] > LabelConfig().table_clearance  # tilted approaches keep off the table
    assert set(np.unique(raw.mask)) - {0} == set(raw.objects)  # every object in view


@pytest.mark.slow
def test_projected_positive_grasp_centres_land_on_their_object_as_often_with_random_views(world):
    """Tilted, turned, zoomed views label grasps as exactly as the top-down camera (12 scenes, 320x240)."""
    rates = {}
    for components in ((), ("camera",)):
        hits = total = 0
        for index in range(12):
            raw = capture(
                world, components, index, seed=7, camera=CameraConfig(width=320, height=240), candidates=5
            )
            camera = Camera(raw.K, raw.pose, 320, 240)
            for (cx, cy, *_), positive, k, extra in zip(
                raw.params, raw.positive, raw.instance, raw.grasp_extra, strict=True
            ):
                if positive:
                    u, v = round(cx), round(cy)
                    total += 1
                    hits += 0 <= u < 320 and 0 <= v < 240 and raw.mask[v, u] == k
                    centre = camera.backproject(cx, cy, extra["depth"])
                    assert np.allclose(camera.project(centre)[:2], [cx, cy], atol=1e-3)
        rates[components] = (hits / total, total)
    (plain_rate, plain_n), (view_rate, view_n) = rates.values()
    assert plain_n >= 40 and view_n >= 40
    assert view_rate >= plain_rate - 0.05 and view_rate > 0.85


def test_the_same_seed_gives_the_same_capture_and_another_seed_another(world):
    a = capture(world, COMPONENTS, index=1)
    b = capture(world, COMPONENTS, index=1)
    c = capture(world, COMPONENTS, index=1, seed=3)
    for field in ("rgb", "depth", "mask", "K", "pose", "params"):
        assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), field
    assert a.scene == b.scene and set(a.scene["randomization"]) == set(COMPONENTS)
    assert not np.array_equal(a.rgb, c.rgb) and a.scene["randomization"] != c.scene["randomization"]


def test_each_component_draws_the_same_whatever_else_is_switched_on(world):
    alone = {c: capture(world, (c,)).scene["randomization"][c] for c in ("appearance", "camera")}
    together = capture(world, COMPONENTS).scene["randomization"]
    assert together["appearance"] == alone["appearance"]
    assert together["camera"] == alone["camera"]


@pytest.mark.parametrize("renderer", ["auto", "tiny"])
def test_the_flat_table_renders_the_box_tables_depth_and_segmentation(renderer):
    camera = Camera.from_config(SMALL.jittered(), np.random.default_rng(5))
    frames = []
    world = World(renderer)
    for flat in (False, True):
        world.flat_table = flat
        world.reset()
        frames.append(camera.render(world))
    world.close()
    box, flat = frames
    assert np.array_equal(box.seg, flat.seg)
    assert np.abs(box.depth - flat.depth).max() < 2e-4 and (box.depth == flat.depth).mean() > 0.99


CLI = ["capture", "--scenes", "2", "--seed", "4", "--size", "48", "64", "--candidates", "1", "--quiet"]


@pytest.mark.slow
def test_a_randomised_capture_is_the_same_for_any_worker_count_and_records_its_draws(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    assert main([*CLI, "--randomize", "all", "-o", str(one), "--workers", "1"]) == 0
    assert main([*CLI, "--randomize", "all", "-o", str(two), "--workers", "2"]) == 0
    files = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file())
    assert len(files) == 1 + 2 * 6
    for name in files:
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
    record = json.loads((one / "capture.json").read_text())["config"]["randomize"]
    assert record["components"] == list(COMPONENTS) and record["camera"]["height"] == [0.5, 1.5]
    scene = json.loads(next(one.glob("s4-000000-*/scene.json")).read_text())
    assert set(scene["randomization"]) == set(COMPONENTS)


def test_a_capture_without_randomisation_records_none(tmp_path):
    assert (
        main([*CLI, "--scenes", "1", "--randomize", "none", "-o", str(tmp_path / "c"), "--workers", "1"]) == 0
    )
    assert "randomize" not in json.loads((tmp_path / "c" / "capture.json").read_text())["config"]
    scene = json.loads(next((tmp_path / "c").glob("*/scene.json")).read_text())
    assert "randomization" not in scene


@pytest.mark.parametrize(
    ("bad", "flag"),
    [
        (["--randomize", "camera", "--jitter"], "--jitter"),
        (["--randomize", "depth", "--no-noise"], "--no-noise"),
        (["--height-range", "0", "1"], "--height-range"),
        (["--hfov-range", "80", "40"], "--hfov-range"),
        (["--max-tilt", "75"], "--max-tilt"),
        (
            ["--randomize", "camera", "--height-range", "0.2", "0.25", "--hfov-range", "20", "25"],
            "--height-range",
        ),
    ],
)
def test_contradicting_or_impossible_randomisation_settings_are_refused_in_one_line(
    bad, flag, tmp_path, capsys
):
    assert main([*CLI, *bad, "-o", str(tmp_path / "cap")]) == 2
    err = capsys.readouterr().err
    assert flag in err and err.count("\n") == 1
    assert not (tmp_path / "cap").exists()


def test_an_unknown_component_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*CLI, "--randomize", "texture", "-o", str(tmp_path / "cap")])
    assert exit_info.value.code == 2 and "--randomize" in capsys.readouterr().err
