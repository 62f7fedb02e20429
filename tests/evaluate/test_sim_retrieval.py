"""Rounds in PyBullet: every method gets the same click on an occluded target, a round ends by the rules, and
every method's round starts from the scene as built, which is built once."""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest

from evaluate.sim import scene as sim_scene
from evaluate.sim.methods import Method, heuristic_grasps, random_grasps
from evaluate.sim.scene import CLICK_MARGIN, SceneConfig, SceneKey
from evaluate.sim.trials import NO_GRASP, Placements, run_scene
from graspdata.sim.world import World


@pytest.fixture(scope="module")
def world():
    w = World("auto")
    yield w
    w.close()


def test_every_method_gets_the_same_click_inside_the_targets_visible_part(world):
    seen: dict[str, list] = {"a": [], "b": []}

    def spy(name: str) -> Method:
        def propose(obs, rng):
            seen[name].append((obs.click, obs.mask == obs.target, obs.attempt))
            return []

        return Method(name, propose)

    config = SceneConfig()  # the evaluation's camera, 640 x 480
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a scene that could not occlude as wanted still names its target
        trials, scene = run_scene(
            world, SceneKey("occluded", 0, 3), config, [spy("a"), spy("b")], Placements()
        )
    ((click, target, attempt),) = seen["a"]
    assert seen["b"][0][0] == click and attempt == 0
    u, v = click
    inside = cv2.distanceTransform(np.pad(target, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    assert inside[v, u] >= min(CLICK_MARGIN, inside.max())  # as far inside as the visible part allows
    assert np.array_equal(seen["b"][0][1], target)
    assert [(r["method"], r["reason"], r["attempt"]) for r in trials] == [
        ("a", NO_GRASP, 0),
        ("b", NO_GRASP, 0),
    ]
    assert scene["target"] == 1


def _renders(seen: list) -> Method:
    def propose(obs, rng):
        seen.append((obs.rgb.copy(), obs.mask.copy()))
        return heuristic_grasps(obs, rng)

    return Method("h", propose)


def test_a_clutter_round_after_another_methods_starts_from_the_scene_as_built(world):
    key, config = SceneKey("cluttered", 0, 3), SceneConfig(objects_per_round=3)
    alone: list = []
    records_alone, _ = run_scene(world, key, config, [_renders(alone)], Placements())
    assert any(
        r["lifted"] for r in records_alone
    )  # the round took objects off: the next copy must have them back
    after: list = []
    records, scene = run_scene(
        world, key, config, [Method("first", heuristic_grasps), _renders(after)], Placements()
    )
    assert [r for r in records if r["method"] == "h"] == records_alone
    assert len(after) == len(alone) and np.array_equal(after[0][0], alone[0][0])
    assert np.array_equal(after[0][1], alone[0][1]) and set(np.unique(after[0][1])) == {0, 1, 2, 3}
    assert set(scene["seconds"]) == {"setup", "first", "h"}


def test_a_round_builds_its_scene_once_for_every_method(world, monkeypatch):
    builds = []
    build = sim_scene.scenes.build
    monkeypatch.setattr(sim_scene.scenes, "build", lambda *a, **k: builds.append(a[1]) or build(*a, **k))
    methods = [Method(name, random_grasps) for name in ("a", "b", "c")]
    records, _ = run_scene(
        world, SceneKey("cluttered", 1, 3), SceneConfig(objects_per_round=2), methods, Placements()
    )
    assert builds == ["cluttered"] and {r["method"] for r in records} == {"a", "b", "c"}


def test_a_restarted_scene_renders_as_built_even_with_an_object_whose_centre_of_mass_is_off_its_origin(world):
    key = SceneKey("cluttered", 35, 0)  # keeps the teddy, whose centre of mass lies 9 cm from its link frame
    st = sim_scene.stage(world, key, SceneConfig())
    assert "teddy" in [obj.name for obj in st.scene.objects]
    built = st.observe()
    poses = [world.pose(body) for body in st.bodies.values()]
    st.restart()
    again = st.observe()
    assert np.array_equal(again.mask, built.mask) and np.array_equal(again.clean, built.clean)
    for (p, q), body in zip(poses, st.bodies.values(), strict=True):
        assert np.allclose(world.pose(body)[0], p, rtol=0, atol=1e-12)
        assert np.allclose(world.pose(body)[1], q, rtol=0, atol=1e-12)  # a quaternion's round trip: a few ulp
