"""The simulated trials' rules without PyBullet: streams, targets, attempts, clutter rounds, the summary."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest

from evaluate.cascade import DetectedObject
from evaluate.grasps import PlanarGrasp
from evaluate.sim.methods import (
    PEER_PEAKS,
    TARGET_PEAKS,
    Method,
    best_overlap,
    cascade_method,
    objects_to_grasp,
    peer_method,
)
from evaluate.sim.report import entry, summarise
from evaluate.sim.scene import Observation, SceneKey
from evaluate.sim.trials import NO_GRASP, WRONG_OBJECT, Placement, attempt, clutter_round, judge
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.gripper import Outcome


def test_scene_streams_are_reproducible_and_independent():
    key = SceneKey("single", 3, 7)
    draw = lambda k, stream, t=0: k.rng(stream, t).random(4).tolist()  # noqa: E731
    assert draw(key, "noise") == draw(SceneKey("single", 3, 7), "noise")
    others = [draw(key, "noise", 1), draw(key, "random"), draw(SceneKey("multiple", 3, 7), "noise"),
              draw(SceneKey("single", 4, 7), "noise"), draw(SceneKey("single", 3, 8), "noise")]  # fmt: skip
    assert all(o != draw(key, "noise") for o in others)


def _obs(target: int | None = None) -> Observation:
    """Three 10x10 objects; object 2 is the highest (nearest the camera), object 3 the lowest."""
    mask = np.zeros((60, 80), np.uint16)
    depth = np.full(mask.shape, 0.70, np.float32)
    for k, (col, z) in enumerate([(5, 0.66), (30, 0.60), (55, 0.68)], 1):
        mask[20:30, col : col + 10] = k
        depth[20:30, col : col + 10] = z
    camera = Camera.from_config(CameraConfig(width=80, height=60))
    return Observation(np.zeros((60, 80, 3), np.uint8), depth, depth, mask, camera, target)


def test_mask_methods_grasp_the_highest_object_first_or_the_target_alone():
    assert objects_to_grasp(_obs()) == [2, 1, 3]
    assert objects_to_grasp(_obs(target=3)) == [3]


def _grasp(u: float, v: float, **extra) -> PlanarGrasp:
    return PlanarGrasp(u, v, 0.0, 10.0, 4.0, 0.65, 1.0, opening_m=0.04, extra=extra)


def test_cascade_keeps_the_detection_that_best_overlaps_the_target():
    obs = _obs(target=3)
    own = obs.mask == 3
    half = own.copy()
    half[:, 60:] = False
    detections = [DetectedObject(obs.mask == 1, np.zeros(5), 1.0), DetectedObject(half, np.zeros(5), 1.0),
                  DetectedObject(own | (obs.mask == 2), np.zeros(5), 1.0)]  # fmt: skip
    assert best_overlap(detections, own) == 1  # IoU 0.5 beats 1/3
    assert best_overlap(detections[:1], own) is None

    regions = []

    class FakeCascade:
        detected = detections

        def __call__(self, rgb, depth, K=None, pose=None, filled=None, region=None):
            regions.append(region)
            return [_grasp(10, 25, object=0), _grasp(58, 25, object=1), _grasp(40, 25, object=2)]

    method = cascade_method("cascade", FakeCascade())
    assert [g.extra["object"] for g in method.propose(obs, None)] == [1]
    assert len(method.propose(_obs(), None)) == 3  # no target: every grasp, as ranked
    assert np.array_equal(regions[0], own) and regions[1] is None  # the target, as the user selects it


def test_a_peer_keeps_its_grasps_centred_on_the_target_those_with_clear_fingers_first():
    # The first grasp's finger would come down on object 2, which stands above its fingertips.
    grasps = [_grasp(28, 25), _grasp(10, 25), _grasp(58, 25), _grasp(40, 40), _grasp(62, 22)]
    tops = []

    def peer(rgb, depth, K=None, top=1):
        tops.append(top)
        return grasps[:top]

    method = peer_method("ggcnn2", peer)
    assert [g.u for g in method.propose(_obs(target=3), None)] == [58, 62]
    assert [g.u for g in method.propose(_obs(), None)] == [10, 58, 40, 62, 28]
    assert tops == [TARGET_PEAKS, PEER_PEAKS]


@dataclass
class FakeStage:
    """A scene whose trials return scripted outcomes, in order."""

    outcomes: list[Outcome]
    target: int | None = None
    bodies: dict[int, int] = field(default_factory=lambda: {k: 10 + k for k in range(1, 6)})
    camera: Camera = field(default_factory=lambda: Camera.from_config(CameraConfig(width=80, height=60)))
    executed: int = 0
    settled: int = 0
    key: SceneKey = field(default_factory=lambda: SceneKey("cluttered", 0, 0))

    def __post_init__(self):
        self.scene = type("S", (), {"target": self.target, "objects": []})()
        self.gripper = self
        self.names = {k: f"obj{k}" for k in self.bodies}

    def trial(self, pose, opening):
        self.executed += 1
        return self.outcomes.pop(0)

    def mask_id(self, body):
        return next((k for k, b in self.bodies.items() if b == body), None)

    def name(self, k):
        return self.names[k]

    def observe(self, attempt=0):
        return _obs()

    def remove(self, k):
        del self.bodies[k]

    def settle(self):
        self.settled += 1


def _method(exhaustive=False, grasps=2) -> Method:
    return Method("m", lambda obs, rng: [_grasp(40, 25) for _ in range(grasps)], exhaustive)


def test_an_attempt_runs_the_first_grasp_or_every_grasp_until_one_succeeds():
    fail, ok = Outcome(False, "slipped", 11), Outcome(True, "success", 12)
    st = FakeStage([fail, ok])
    assert attempt(st, _method(), _method().propose(None, None), Placement("true"))["reason"] == "slipped"
    assert st.executed == 1
    st = FakeStage([fail, Outcome(False, "collision"), fail, ok])
    record = attempt(st, _method(True, 4), _method(True, 4).propose(None, None), Placement("true"))
    assert record["success"] and record["tries"] == 4 and record["object"] == 2
    st = FakeStage([Outcome(False, "collision"), fail, fail])
    record = attempt(st, _method(True, 3), _method(True, 3).propose(None, None), Placement("true"))
    assert not record["success"] and record["reason"] == "slipped" and record["tries"] == 3
    record = attempt(st, _method(), [], Placement("true"))
    assert record == {"success": False, "reason": NO_GRASP, "object": None, "grasp": None, "tries": 0}


def test_lifting_another_object_than_the_occluded_target_is_a_failure():
    st = FakeStage([], target=1)
    assert judge(st, Outcome(True, "success", 12)) == (False, WRONG_OBJECT, 2)
    assert judge(st, Outcome(True, "success", 11)) == (True, "success", 1)
    assert judge(FakeStage([]), Outcome(True, "success", 12)) == (True, "success", 2)


def _round(outcomes, method=None, objects=5):
    st = FakeStage(outcomes, bodies={k: 10 + k for k in range(1, objects + 1)})
    return clutter_round(st, method or _method(), Placement("true")), st


def test_a_clutter_round_stops_after_two_failures_in_a_row():
    ok = lambda body: Outcome(True, "success", body)  # noqa: E731
    fail = Outcome(False, "collision")
    records, st = _round([ok(11), fail, ok(13), fail, fail, ok(14)])
    assert [r["reason"] for r in records] == ["success", "collision", "success", "collision", "collision"]
    assert [r["remaining"] for r in records] == [4, 4, 3, 3, 3] and st.settled == 5
    assert all(r["objects"] == 5 for r in records) and [r["attempt"] for r in records] == [0, 1, 2, 3, 4]
    result = entry(records, clutter=True)
    assert result["cleared"] == pytest.approx(2 / 5) and result["rate"] == pytest.approx(2 / 5)
    assert result["reasons"]["collision"] == 3 and result["rounds"] == 1


def test_a_clutter_round_ends_when_the_table_is_clear_or_no_grasp_is_found():
    records, _ = _round([Outcome(True, "success", 11 + k) for k in range(3)], objects=3)
    assert len(records) == 3 and records[-1]["remaining"] == 0
    assert entry(records, clutter=True)["cleared"] == 1.0
    records, st = _round([], method=_method(grasps=0))
    assert [r["reason"] for r in records] == [NO_GRASP] and st.settled == 0
    assert entry(records, clutter=True)["cleared"] == 0.0


def test_the_summary_has_the_issue_layout():
    rows = [{"kind": "single", "index": i, "method": "random", "camera": c, "success": i < 3,
             "reason": "success" if i < 3 else "slipped"} for i in range(4) for c in ("true", "calibrated")]  # fmt: skip
    scenes = [
        {"scene": {"kind": "single", "index": i}, "seconds": {"setup": 1.0, "random": 0.5}} for i in range(4)
    ]
    summary = json.loads(json.dumps(summarise(rows, scenes, ["single"], ["random"], ["true", "calibrated"])))
    result = summary["single"]["random"]
    assert (result["successes"], result["attempts"], result["rate"]) == (3, 4, 0.75)
    assert result["ci"][0] < 0.75 < result["ci"][1] and result["reasons"]["slipped"] == 1
    assert result["calibrated"]["successes"] == 3 and result["seconds"] == 0.5
    assert "cleared" not in result


def test_a_calibrated_placement_moves_the_camera_by_the_error():
    true = Camera.from_config(CameraConfig())
    error = np.eye(4)
    error[:3, 3] = [0.01, 0, 0]
    placed = Placement("calibrated", error).camera(true)
    assert np.allclose(placed.pose, true.pose @ error) and np.allclose(placed.K, true.K)
    assert Placement("true").camera(true) is true
