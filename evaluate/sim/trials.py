"""Executing proposed grasps: one attempt per scene (single, multiple), target retrieval (occluded) or
clutter-removal rounds (cluttered).

An image grasp becomes a gripper pose through graspdata.sim.planar.planar_to_pose with the camera the grasp
is placed by: the true one, or the hand-eye calibrated one (the scene is always rendered by the true camera).
Single, multiple: every method gets the same render and its first grasp runs from the same saved state (trials
are independent of their order). Occluded and cluttered: each method works on its own copy of the scene (built
once, and restarted from the state it was built in for each method), and a lifted object is removed and the world
continues (re-rendered) from the state the attempt left it in.
Occluded: attempts at the clicked target go on until it is lifted, the method proposes nothing, or the budget
(the objects in the scene plus one) is spent. Cluttered, as ethz-asl/vgn runs clutter removal: until the table
is clear, the method proposes nothing, or MAX_FAILURES grasps fail in a row.
"""

from __future__ import annotations

import itertools
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from evaluate.grasps import PlanarGrasp
from evaluate.sim.methods import Method
from evaluate.sim.scene import Observation, SceneConfig, SceneKey, Stage, stage
from graspdata.sim.camera import Camera
from graspdata.sim.gripper import Outcome
from graspdata.sim.planar import planar_to_pose
from graspdata.sim.world import World

NO_GRASP = "no_grasp_found"
WRONG_OBJECT = "wrong_object"
FAILURES = ("nothing_grasped", "slipped", "collision", NO_GRASP, WRONG_OBJECT)
MAX_FAILURES = 2  # consecutive failed attempts that end a clutter round


@dataclass(frozen=True)
class Placement:
    """How grasps are placed in the world: by the true camera, or with a calibration's error applied to it."""

    name: str
    error: np.ndarray | None = None  # 4x4 true-camera-from-calibrated-camera (None: the true camera)

    def camera(self, true: Camera) -> Camera:
        if self.error is None:
            return true
        return Camera(true.K, true.pose @ self.error, true.width, true.height, true.near, true.far)


PLACEMENTS = ("true", "calibrated")  # the cameras grasps are placed by


@dataclass(frozen=True, eq=False)
class Placements:
    """The placements of each method's grasps, its primary one first: without a calibration the true camera's;
    with one the calibrated camera's (as a robot places them), and the true camera's beside it for the
    methods of `true_camera` (None: every method)."""

    error: np.ndarray | None = None  # the calibration's error (Placement.error); None: no calibration
    true_camera: tuple[str, ...] | None = None

    @property
    def primary(self) -> str:
        return PLACEMENTS[0] if self.error is None else PLACEMENTS[1]

    def names(self) -> list[str]:
        """Every placement a method may get, the primary first."""
        return [self.primary] + ([PLACEMENTS[0]] if self.error is not None else [])

    def of(self, method: str) -> list[Placement]:
        """The placements of `method`'s grasps, its primary one first."""
        if self.error is None:
            return [Placement(PLACEMENTS[0])]
        also = self.true_camera is None or method in self.true_camera
        return [Placement(PLACEMENTS[1], self.error)] + ([Placement(PLACEMENTS[0])] if also else [])


def judge(st: Stage, outcome: Outcome) -> tuple[bool, str, int | None]:
    """(success, reason, mask id of the lifted object); lifting anything but an occluded scene's target fails."""
    k = st.mask_id(outcome.body) if outcome.body >= 0 else None
    if outcome.success and st.scene.target is not None and k != st.scene.target:
        return False, WRONG_OBJECT, k
    return outcome.success, outcome.reason, k


def execute(st: Stage, camera: Camera, g: PlanarGrasp) -> Outcome:
    pose, _ = planar_to_pose(camera, g.u, g.v, g.depth, g.theta, g.opening)
    return st.gripper.trial(pose, g.opening_m)


def grasp_record(g: PlanarGrasp) -> dict:
    fields = {"u": g.u, "v": g.v, "theta": g.theta, "opening": g.opening, "jaw": g.jaw, "depth": g.depth}
    fields.update(opening_m=g.opening_m, quality=g.quality)
    return {k: round(float(v), 6) for k, v in fields.items()}


def attempt(st: Stage, method: Method, grasps: Iterable[PlanarGrasp], placement: Placement) -> dict:
    """Execute a method's first grasp (if exhaustive, every grasp until one succeeds, or one meant to take off
    what lies on the target lifts it); the attempt's record. `lifted`: its last trial lifted `object`."""
    camera = placement.camera(st.camera)
    reasons: Counter = Counter()
    for g in grasps:
        outcome = execute(st, camera, g)
        success, reason, k = judge(st, outcome)
        reasons[reason] += 1
        removed = outcome.success and g.extra.get("removal", False)
        if success or removed or not method.exhaustive:
            break
    tries = sum(reasons.values())
    if not tries:
        return {"success": False, "reason": NO_GRASP, "object": None, "lifted": False, "removal": False,
                "grasp": None, "tries": 0, "below_threshold": False}  # fmt: skip
    if not (success or removed):  # the exhaustive oracle: its most frequent failure (ties in FAILURES order)
        reason = max(FAILURES, key=lambda r: reasons[r])
    return {"success": bool(success), "reason": reason, "object": k, "lifted": bool(outcome.success),
            "removal": bool(g.extra.get("removal", False)), "grasp": grasp_record(g), "tries": tries,
            "below_threshold": bool(g.extra.get("below_threshold", False))}  # fmt: skip


def _base(key: SceneKey, method: Method, placement: Placement, t: int) -> dict:
    return {"kind": key.kind, "index": key.index, "seed": key.seed, "method": method.name,
            "camera": placement.name, "attempt": t}  # fmt: skip


def _named(st: Stage, record: dict) -> dict:
    record["name"] = None if record["object"] is None else st.name(record["object"])
    return record


def one_attempt(
    world: World, key: SceneKey, config: SceneConfig, methods: list[Method], places: Placements
) -> tuple[list[dict], dict]:
    """Single, multiple: every method's first grasp on the same render, from the same state."""
    start = time.perf_counter()
    st, warning = _stage(world, key, config)
    obs = st.observe()
    seconds = {"setup": time.perf_counter() - start}
    records = []
    for method in methods:
        start = time.perf_counter()
        placed = places.of(method.name)
        proposals = itertools.tee(method.propose(obs, key.rng(method.stream)), len(placed))
        for n, (placement, grasps) in enumerate(zip(placed, proposals, strict=True)):
            record = _base(key, method, placement, 0) | attempt(st, method, grasps, placement)
            records.append(_named(st, record) | {"objects": len(st.bodies)})
            if n == 0:  # its proposals and its primary placement's trial
                seconds[method.name] = time.perf_counter() - start
    return records, _scene_record(key, st, seconds, warning)


def _step(st: Stage, method: Method, placement: Placement, t: int, placed: int) -> dict:
    """Attempt t of a round: render, propose, execute; an object its last trial lifted leaves the scene."""
    obs: Observation = st.observe(t)
    record = attempt(st, method, method.propose(obs, st.key.rng(method.stream, t)), placement)
    if record["lifted"] and record["object"] is not None:
        st.remove(record["object"])
    return _named(st, _base(st.key, method, placement, t) | record) | {"objects": placed}


def clutter_round(st: Stage, method: Method, placement: Placement) -> list[dict]:
    """One clutter-removal round of `method` on a restarted scene; the records of its attempts."""
    placed, failures, t, records = len(st.bodies), 0, 0, []
    while st.bodies and failures < MAX_FAILURES:
        record = _step(st, method, placement, t, placed)
        failures = 0 if record["success"] else failures + 1
        if record["reason"] != NO_GRASP:
            st.settle()
        records.append(record | {"remaining": len(st.bodies)})
        if record["reason"] == NO_GRASP:
            break
        t += 1
    return records


def retrieval_round(st: Stage, method: Method, placement: Placement) -> list[dict]:
    """Target retrieval of `method` on a restarted occluded scene: attempts until the target is lifted, the
    method proposes nothing, the target leaves the table, or the objects in the scene plus one were made."""
    placed, records = len(st.bodies), []
    for t in range(placed + 1):
        if st.scene.target not in st.bodies:
            break
        record = _step(st, method, placement, t, placed)
        done = record["success"] or record["reason"] == NO_GRASP
        if not done:
            st.settle()
        records.append(record | {"remaining": len(st.bodies)})
        if done:
            break
    return records


Round = Callable[[Stage, Method, Placement], list[dict]]


def rounds_scene(
    world: World,
    key: SceneKey,
    config: SceneConfig,
    methods: list[Method],
    places: Placements,
    play: Round,
) -> tuple[list[dict], dict]:
    """Every method's round (`play`, one per placement), each on its own copy of the scene: built once, and
    restarted from the state it was built in for every round (Stage.restart).

    A method's seconds are its primary placement's round, its restart included; `setup` is the build."""
    start = time.perf_counter()
    st, warning = _stage(world, key, config)
    records, seconds = [], {"setup": time.perf_counter() - start}
    for method in methods:
        for n, placement in enumerate(places.of(method.name)):
            start = time.perf_counter()
            st.restart()
            records += play(st, method, placement)
            if n == 0:
                seconds[method.name] = time.perf_counter() - start
    return records, _scene_record(key, st, seconds, warning)


ROUNDS: dict[str, Round] = {"occluded": retrieval_round, "cluttered": clutter_round}


def run_scene(
    world: World, key: SceneKey, config: SceneConfig, methods: list[Method], places: Placements
) -> tuple[list[dict], dict]:
    """The trial records and the scene record of one scene, of the methods that run in its kind."""
    methods = [m for m in methods if m.runs_in(key.kind)]
    if key.kind in ROUNDS and methods:
        return rounds_scene(world, key, config, methods, places, ROUNDS[key.kind])
    return one_attempt(world, key, config, methods, places)


def _stage(world: World, key: SceneKey, config: SceneConfig) -> tuple[Stage, str | None]:
    """The built scene, and the scene builder's warning (an occluded scene that could not occlude)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        st = stage(world, key, config)
    return st, "; ".join(str(w.message) for w in caught) or None


def _scene_record(key: SceneKey, st: Stage, seconds: dict, warning: str | None) -> dict:
    scene = st.scene
    return {
        "scene": {"kind": key.kind, "index": key.index, "seed": key.seed},
        "objects": [o.name for o in scene.objects],
        "target": scene.target,
        "visible": None if scene.visible is None else round(float(scene.visible), 4),
        "warning": warning,
        "seconds": {k: round(v, 4) for k, v in seconds.items()},
    }
