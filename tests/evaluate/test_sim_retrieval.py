"""Occluded scenes in PyBullet: every method gets the same click on the target, and a round ends by the rules."""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest

from evaluate.sim.methods import Method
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
