"""The simulated trials' rules without PyBullet: streams, targets, attempts, clutter rounds, the summary."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest

import evaluate.sim.trials as sim_trials
from evaluate.baselines import heuristic_candidates
from evaluate.cascade import DetectedObject
from evaluate.grasps import PlanarGrasp, fingers_clear
from evaluate.sim.methods import (
    ORACLE_TARGET,
    PEER_PEAKS,
    TARGET_PEAKS,
    Method,
    best_overlap,
    cascade_method,
    checked_heuristic_grasps,
    covering,
    heuristic_grasps,
    objects_to_grasp,
    oracle_target_method,
    peer_method,
    pick,
    retrieval_order,
)
from evaluate.sim.report import entry, summarise
from evaluate.sim.scene import Observation, SceneKey, draw_click
from evaluate.sim.trials import (
    NO_GRASP,
    WRONG_OBJECT,
    Placement,
    Placements,
    attempt,
    clutter_round,
    judge,
    retrieval_round,
    run_scene,
)
from graspdata.masks import mask_heuristic_grasp
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.gripper import Outcome


def test_scene_streams_are_reproducible_and_independent():
    key = SceneKey("single", 3, 7)
    draw = lambda k, stream, t=0: k.rng(stream, t).random(4).tolist()  # noqa: E731
    assert draw(key, "noise") == draw(SceneKey("single", 3, 7), "noise")
    others = [draw(key, "noise", 1), draw(key, "random"), draw(SceneKey("multiple", 3, 7), "noise"),
              draw(SceneKey("single", 4, 7), "noise"), draw(SceneKey("single", 3, 8), "noise")]  # fmt: skip
    assert all(o != draw(key, "noise") for o in others)


def _obs(target: int | None = None, click: tuple[int, int] | None = None, attempt: int = 0) -> Observation:
    """Three 10x10 objects; object 2 is the highest (nearest the camera), object 3 the lowest."""
    mask = np.zeros((60, 80), np.uint16)
    depth = np.full(mask.shape, 0.70, np.float32)
    for k, (col, z) in enumerate([(5, 0.66), (30, 0.60), (55, 0.68)], 1):
        mask[20:30, col : col + 10] = k
        depth[20:30, col : col + 10] = z
    camera = Camera.from_config(CameraConfig(width=80, height=60))
    return Observation(np.zeros((60, 80, 3), np.uint8), depth, depth, mask, camera, target, click, attempt)


def _covered(attempt: int = 0) -> Observation:
    """Target 1 (rows 20-39, cols 20-39, 0.68 m) clicked at (25, 30); object 2 lies on it (cols 40-49, its edge
    6 cm higher); object 3 beside it is lower (rows 40-44); object 4 is high but apart (cols 60-69)."""
    mask = np.zeros((60, 80), np.uint16)
    depth = np.full(mask.shape, 0.70, np.float32)
    for k, (rows, cols, z) in enumerate(
        [
            ((20, 40), (20, 40), 0.68),
            ((20, 40), (40, 50), 0.62),
            ((40, 45), (20, 40), 0.69),
            ((20, 40), (60, 70), 0.55),
        ],
        1,
    ):
        mask[slice(*rows), slice(*cols)] = k
        depth[slice(*rows), slice(*cols)] = z
    camera = Camera.from_config(CameraConfig(width=80, height=60))
    return Observation(np.zeros((60, 80, 3), np.uint8), depth, depth, mask, camera, 1, (25, 30), attempt)


def _ids(obs: Observation, aims: list[tuple[np.ndarray, bool]]) -> list[tuple[int, int, bool]]:
    """(mask id, pixels, removal) of each mask to grasp."""
    return [(int(np.max(obs.mask[m])), int(m.sum()), removal) for m, removal in aims]


def test_mask_methods_grasp_the_highest_object_first_or_the_true_component_under_the_click():
    assert _ids(_obs(), objects_to_grasp(_obs())) == [(2, 100, False), (1, 100, False), (3, 100, False)]
    obs = _obs(target=3, click=(63, 25))
    obs.mask[20:30, 59:61] = 0  # the target shows in two pieces: cols 55-58 and 61-64
    assert _ids(obs, objects_to_grasp(obs)) == [(3, 40, False)]  # the piece under the click
    assert objects_to_grasp(_obs(target=3)) == []  # no click: nothing to grasp


def test_the_click_lies_well_inside_the_visible_part_and_follows_its_generator():
    visible = np.zeros((40, 60), bool)
    visible[5:25, 5:25] = True  # a 20 px square
    visible[30, :] = True  # and a line one pixel wide
    clicks = {draw_click(visible, np.random.default_rng(seed)) for seed in range(40)}
    assert len(clicks) > 10 and all(8 <= u <= 21 and 8 <= v <= 21 for u, v in clicks)
    assert draw_click(visible, np.random.default_rng(3)) == draw_click(visible, np.random.default_rng(3))
    thin = np.zeros((40, 60), bool)
    thin[10:13, 5:50] = True  # 3 px wide: its middle row is the innermost
    assert {draw_click(thin, np.random.default_rng(s))[1] for s in range(20)} == {11}
    assert draw_click(np.zeros((4, 4), bool), np.random.default_rng(0)) is None
    key = SceneKey("occluded", 2, 0)
    assert key.rng("click", 1).random() != key.rng("click", 0).random() != key.rng("random", 0).random()


def test_a_click_picks_the_mask_under_it_by_score_else_the_nearest():
    a, b, c = (np.zeros((10, 10), bool) for _ in range(3))
    a[2:6, 2:6] = b[3:8, 3:8] = c[8:10, 8:10] = True
    assert pick([a, b, c], [0.9, 0.8, 1.0], (4, 4)) == 0  # in a and b: a's score
    assert pick([a, b, c], [0.7, 0.8, 1.0], (4, 4)) == 1
    assert pick([a, b, c], [0.9, 0.8, 0.5], (9, 1)) == 1  # in none: b is nearest
    assert pick([], [], (0, 0)) is None


def _grasp(u: float, v: float, **extra) -> PlanarGrasp:
    return PlanarGrasp(u, v, 0.0, 10.0, 4.0, 0.65, 1.0, opening_m=0.04, extra=extra)


class SpyCascade:
    """Records every call's keyword arguments; returns one grasp per detection at its mask's first pixel."""

    def __init__(self, detections: list[DetectedObject]):
        self.detected = detections
        self.calls: list[dict] = []

    def __call__(self, rgb, depth, **kwargs):
        self.calls.append(kwargs)
        first = [np.argwhere(d.mask)[0] for d in self.detected]
        return [_grasp(float(c), float(r), object=k) for k, (r, c) in enumerate(first)]


def test_the_cascade_never_receives_the_true_mask_of_an_occluded_target():
    obs = _obs(target=3, click=(58, 25))
    spy = SpyCascade([DetectedObject(obs.mask == 3, np.zeros(5), 0.9)])
    cascade_method("cascade", spy).propose(obs, None)
    (call,) = spy.calls
    assert call.get("region") is None and call.get("instance_mask") is None
    truth = obs.mask == 3
    assert not any(
        isinstance(v, np.ndarray) and v.shape == truth.shape and v.dtype == bool for v in call.values()
    )


def test_the_cascade_grasps_its_detection_under_the_click_even_merged_with_the_occluder():
    obs = _obs(target=3, click=(63, 25))
    own = obs.mask == 3
    piece = own.copy()
    piece[:, 62:] = False  # 70% of the target, not under the click
    merged = own | (obs.mask == 2)  # the target and the object next to it as one detection
    detections = [DetectedObject(obs.mask == 1, np.zeros(5), 1.0), DetectedObject(piece, np.zeros(5), 0.95),
                  DetectedObject(merged, np.zeros(5), 0.6)]  # fmt: skip
    assert best_overlap(detections, own) == 1  # what the true mask would choose
    method = cascade_method("cascade", SpyCascade(detections))
    assert [g.extra["object"] for g in method.propose(obs, None)] == [2]
    assert len(method.propose(_obs(), None)) == 3  # no target: every grasp, as ranked
    assert method.propose(_obs(target=3), None) == []  # a target without a click: nothing


def test_the_oracle_selection_row_cuts_the_detections_to_the_true_target_mask():
    obs = _obs(target=3, click=(63, 25))
    own = obs.mask == 3
    half = own.copy()
    half[:, 60:] = False
    spy = SpyCascade(
        [DetectedObject(obs.mask == 1, np.zeros(5), 1.0), DetectedObject(half, np.zeros(5), 1.0)]
    )
    method = oracle_target_method(ORACLE_TARGET, spy)
    assert [g.extra["object"] for g in method.propose(obs, None)] == [1]
    assert np.array_equal(spy.calls[0]["region"], own)
    assert method.runs_in("occluded") and not method.runs_in("single") and not method.runs_in("cluttered")


def test_after_a_failed_attempt_the_object_lying_on_the_target_comes_first():
    obs = _covered()
    masks = [obs.mask == k for k in (1, 2, 3, 4)]
    assert covering(masks, 0, obs.depth) == [1]  # not 3 (lower) nor 4 (apart)
    assert retrieval_order(masks, [1.0] * 4, obs) == [0]  # the first attempt: the target itself
    assert retrieval_order(masks, [1.0] * 4, _covered(attempt=1)) == [1, 0]
    assert _ids(obs, objects_to_grasp(_covered(attempt=1))) == [(2, 200, True), (1, 400, False)]
    spy = SpyCascade([DetectedObject(m, np.zeros(5), 0.9) for m in masks])
    grasps = cascade_method("cascade", spy).propose(_covered(attempt=1), None)
    assert [(g.extra["object"], g.extra["removal"]) for g in grasps] == [(1, True), (0, False)]


def test_a_peer_tries_its_grasp_nearest_the_click_or_its_best_clear_one_without_a_target():
    # The first grasp's finger would come down on object 2, which stands above its fingertips.
    grasps = [_grasp(28, 25), _grasp(10, 25), _grasp(58, 25), _grasp(40, 40), _grasp(62, 22)]
    tops = []

    def peer(rgb, depth, K=None, top=1):
        tops.append(top)
        return grasps[:top]

    method = peer_method("ggcnn2", peer)
    assert [g.u for g in method.propose(_obs(target=3, click=(60, 23)), None)] == [62, 58, 40, 28, 10]
    assert [g.u for g in method.propose(_obs(), None)] == [10, 58, 40, 62, 28]
    assert method.propose(_obs(target=3), None) == []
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
        self.built, self.restarts = dict(self.bodies), 0

    def restart(self):
        self.bodies, self.restarts = dict(self.built), self.restarts + 1

    def trial(self, pose, opening):
        self.executed += 1
        return self.outcomes.pop(0)

    def mask_id(self, body):
        return next((k for k, b in self.bodies.items() if b == body), None)

    def name(self, k):
        return self.names[k]

    def observe(self, attempt=0):
        return _obs(self.target, None if self.target is None else (58, 25), attempt)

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
    assert record == {"success": False, "reason": NO_GRASP, "object": None, "lifted": False, "removal": False,
                      "grasp": None, "tries": 0, "below_threshold": False}  # fmt: skip


def test_an_exhaustive_attempt_stops_when_it_takes_off_what_lies_on_the_target():
    fail, coverer = Outcome(False, "collision"), Outcome(True, "success", 12)
    grasps = [_grasp(40, 25, removal=True) for _ in range(3)] + [_grasp(58, 25)]
    st = FakeStage([fail, coverer, Outcome(True, "success", 11)], target=1)
    record = attempt(st, _method(True), grasps, Placement("true"))
    assert (record["success"], record["reason"], record["object"]) == (False, WRONG_OBJECT, 2)
    assert record["lifted"] and record["removal"] and record["tries"] == 2
    st = FakeStage([coverer, Outcome(True, "success", 11)], target=1)  # a target grasp lifting the occluder
    record = attempt(st, _method(True), [_grasp(58, 25), _grasp(58, 25)], Placement("true"))
    assert record["success"] and record["tries"] == 2 and not record["removal"]


def _retrieval(outcomes: list[Outcome]) -> tuple[list[dict], FakeStage, list[int]]:
    """A retrieval round of target 1 under object 2: the method aims at the target first, then at object 2."""
    st = FakeStage(outcomes, target=1, bodies={1: 11, 2: 12}, key=SceneKey("occluded", 0, 0))
    seen = []

    def propose(obs, rng):
        seen.append(obs.attempt)
        return [_grasp(58, 25, removal=obs.attempt > 0 and 2 in st.bodies)]

    return retrieval_round(st, Method("m", propose), Placement("true")), st, seen


def test_retrieval_takes_off_the_covering_object_and_succeeds_only_when_the_target_is_lifted():
    records, st, seen = _retrieval([Outcome(False, "collision"), Outcome(True, "success", 12),
                                    Outcome(True, "success", 11)])  # fmt: skip
    assert [(r["success"], r["reason"], r["object"], r["removal"]) for r in records] == [
        (False, "collision", None, False), (False, WRONG_OBJECT, 2, True), (True, "success", 1, False)]  # fmt: skip
    assert [r["remaining"] for r in records] == [2, 1, 0] and seen == [0, 1, 2] and st.settled == 2
    records, st, _ = _retrieval([Outcome(True, "success", 12)] + [Outcome(False, "slipped", 11)] * 3)
    assert len(records) == 3 and not any(r["success"] for r in records)  # the budget: 2 objects + 1
    assert [r["object"] for r in records] == [2, 1, 1] and 2 not in st.bodies and len(st.outcomes) == 1
    records, _, _ = _retrieval([Outcome(True, "success", 11)])
    assert len(records) == 1 and records[0]["success"]


def test_the_occluded_summary_gives_the_retrieval_rate_and_the_first_attempts():
    rounds = [["success"], ["collision", WRONG_OBJECT, "success"], ["collision", "slipped", "slipped"]]
    rows = [{"kind": "occluded", "index": i, "attempt": t, "method": "m", "camera": "true", "success": r == "success",
             "reason": r} for i, reasons in enumerate(rounds) for t, r in enumerate(reasons)]  # fmt: skip
    scenes = [
        {"scene": {"kind": "occluded", "index": i}, "seconds": {"setup": 1.0, "m": 0.5}} for i in range(3)
    ]
    result = summarise(rows[::-1], scenes, ["occluded"], ["m"], ["true"])["occluded"]["m"]
    assert (result["successes"], result["attempts"], result["rate"]) == (2, 3, pytest.approx(2 / 3))
    assert (result["first_successes"], result["first_attempt"]) == (1, pytest.approx(1 / 3))
    assert result["first_attempt_ci"][0] < 1 / 3 < result["first_attempt_ci"][1]
    assert (
        result["grasp_attempts"] == 7
        and result["reasons"]["slipped"] == 1
        and sum(result["reasons"].values()) == 1
    )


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
    rows = [{"kind": "single", "index": i, "method": "random", "camera": c, "success": i < n,
             "reason": "success" if i < n else "slipped"} for i in range(4) for c, n in (("true", 2), ("calibrated", 3))]  # fmt: skip
    scenes = [
        {"scene": {"kind": "single", "index": i}, "seconds": {"setup": 1.0, "random": 0.5}} for i in range(4)
    ]
    summary = json.loads(json.dumps(summarise(rows, scenes, ["single"], ["random"], ["calibrated", "true"])))
    result = summary["single"]["random"]
    assert (result["successes"], result["attempts"], result["rate"]) == (3, 4, 0.75)
    assert result["ci"][0] < 0.75 < result["ci"][1] and result["reasons"]["slipped"] == 1
    assert result["camera"] == "calibrated" and result["true"]["successes"] == 2 and result["seconds"] == 0.5
    assert "cleared" not in result
    calibrated_only = [r for r in rows if r["camera"] == "calibrated"]
    result = summarise(calibrated_only, scenes, ["single"], ["random"], ["calibrated", "true"])["single"][
        "random"
    ]
    assert "true" not in result and result["attempts"] == 4  # a placement it did not run has no entry


def test_with_a_calibration_every_method_is_placed_by_it_and_some_by_the_true_camera_too():
    error = np.eye(4)
    assert [p.name for p in Placements().of("cascade")] == ["true"]
    both = Placements(error)
    assert both.primary == "calibrated" and [p.name for p in both.of("random")] == ["calibrated", "true"]
    some = Placements(error, ("cascade",))
    assert [p.name for p in some.of("cascade")] == ["calibrated", "true"]
    assert [p.name for p in some.of("random")] == ["calibrated"] and some.names() == ["calibrated", "true"]
    assert some.of("random")[0].error is error


class _Clock:
    """perf_counter's stand-in: only a trial moves it, by one second."""

    now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.mark.parametrize("kind, trials_a_round", [("single", 1), ("cluttered", 2)])
def test_a_method_s_seconds_are_its_primary_placement_s(monkeypatch, kind, trials_a_round):
    clock, built = _Clock(), []

    def build(world, key, config):
        st = FakeStage([Outcome(False, "slipped")] * 8, bodies={1: 11})
        built.append(st)
        st.scene.visible = None
        scripted = st.trial

        def timed(pose, opening):
            clock.now += 1.0
            return scripted(pose, opening)

        st.trial = timed
        return st, None

    monkeypatch.setattr(sim_trials, "_stage", build)
    monkeypatch.setattr(sim_trials.time, "perf_counter", clock)
    records, scene = run_scene(None, SceneKey(kind, 0, 0), None, [_method()], Placements(np.eye(4)))
    assert [r["camera"] for r in records] == ["calibrated"] * trials_a_round + ["true"] * trials_a_round
    assert scene["seconds"]["m"] == trials_a_round  # the calibrated placement's trials, not both placements'
    assert len(built) == 1 and built[0].restarts == (
        2 if kind == "cluttered" else 0
    )  # one build, a restart a round


def test_a_calibrated_placement_moves_the_camera_by_the_error():
    true = Camera.from_config(CameraConfig())
    error = np.eye(4)
    error[:3, 3] = [0.01, 0, 0]
    placed = Placement("calibrated", error).camera(true)
    assert np.allclose(placed.pose, true.pose @ error) and np.allclose(placed.K, true.K)
    assert Placement("true").camera(true) is true


def _bar_beside_a_pillar() -> Observation:
    """A bar (object 1, rows 55-64, cols 40-119) with a tall pillar (object 2) over its middle's upper edge."""
    mask = np.zeros((120, 160), np.uint16)
    depth = np.full(mask.shape, 0.70, np.float32)
    mask[55:65, 40:120], depth[55:65, 40:120] = 1, 0.66
    mask[38:54, 72:88], depth[38:54, 72:88] = 2, 0.50
    camera = Camera.from_config(CameraConfig(width=160, height=120))
    return Observation(np.zeros((120, 160, 3), np.uint8), depth, depth, mask, camera, 1, (60, 60), 0)


def test_the_heuristic_candidates_start_with_the_heuristic_and_lie_on_the_mask():
    bar = _bar_beside_a_pillar().mask == 1
    found = heuristic_candidates(bar)
    u0, v0, theta = mask_heuristic_grasp(bar)
    assert len(found) == 24 and found[0] == (u0, v0, theta)
    assert all(bar[round(v), round(u)] for u, v, _ in found)
    turns = {round(np.rad2deg((t - theta) % np.pi)) % 180 for _, _, t in found}
    assert turns == {0, 20, 160, 90}
    assert sorted({u for u, _, _ in found[:20]}) == [
        55.0,
        67.0,
        79.0,
        91.0,
        103.0,
    ]  # +-15, +-30% of the length


def test_the_checked_heuristic_moves_to_a_candidate_whose_fingers_clear_the_pillar():
    obs = _bar_beside_a_pillar()
    plain, checked = heuristic_grasps(obs, None)[0], checked_heuristic_grasps(obs, None)[0]
    assert (plain.u, plain.theta) == (79.0, checked.theta) and not fingers_clear(plain, obs.depth, obs.focal)
    assert fingers_clear(checked, obs.depth, obs.focal) and checked.u != plain.u
