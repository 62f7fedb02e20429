"""What proposes grasps in the simulated trials: every method maps an Observation to PlanarGrasps, best first.

The cascade, its Q-Net ablation (`centre`) and its first-candidate ablation (`unchecked`: no finger check) see
only RGB-D, K and the camera pose; a peer sees RGB-D and K. The cascade, `centre` and the peers try their best
candidate whose fingers can descend (evaluate.grasps.fingers_clear, a depth-image check).
The random and heuristic baselines get the TRUE instance mask (a strong version of them) and finish their
grasp point and angle through evaluate.grasps.complete, the rule every method shares. The oracle proposes the
simulation-verified label candidates (graspdata.sim.labels) on the true masks from the clean depth, as the
capture labels scenes; it is executed exhaustively (success if any candidate succeeds).

Occluded scenes name a target (a user pointing at it): mask methods grasp its mask, the cascade keeps the
grasp of its detection that best overlaps the target's true mask (IoU), a peer its best grasps whose centre
lies on the target's mask.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from evaluate.baselines import random_grasp
from evaluate.cascade import Cascade, CascadeOptions, DetectedObject, hole_filled
from evaluate.grasps import PlanarGrasp, clear_first, complete
from evaluate.peers import Peer
from evaluate.sim.scene import Observation
from graspdata.errors import GraspDataError
from graspdata.masks import mask_heuristic_grasp
from graspdata.sim.gripper import FINGER_WIDTH
from graspdata.sim.labels import LabelConfig, candidates
from graspdata.sim.planar import pose_to_planar
from train.bundle import Bundle

BASELINES = ("random", "heuristic", "oracle")
MODEL_METHODS = ("cascade", "centre", "unchecked")
METHODS = (*MODEL_METHODS, *BASELINES)
TARGET_PEAKS = 20  # grasps a peer ranks in an occluded scene, to find its best one on the target
PEER_PEAKS = 6  # a peer's best peaks, of which its first with clear fingers is tried (as the cascade's check)
LABELS = LabelConfig()

Propose = Callable[[Observation, np.random.Generator], Iterable[PlanarGrasp]]  # best first


@dataclass
class Method:
    """A named grasp proposer; `exhaustive`: execute its proposals in turn until one succeeds (the oracle)."""

    name: str
    propose: Propose
    exhaustive: bool = False
    stream: str = "random"  # the scene's generator it draws from (evaluate.sim.scene.STREAMS)


def objects_to_grasp(obs: Observation) -> list[int]:
    """The target alone in an occluded scene, else every visible object, the highest first."""
    if obs.target is not None:
        return [obs.target] if obs.target in obs.visible() else []
    visible = obs.visible()
    height = [np.nanpercentile(obs.depth[obs.mask == k], 5) for k in visible]  # camera_z: the highest first
    return [visible[i] for i in np.argsort(height, kind="stable")]


def random_grasps(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
    """A random pixel of a random object's true mask with a random closing angle."""
    objects = objects_to_grasp(obs)
    if not objects:
        return []
    mask = obs.mask == objects[int(rng.integers(len(objects)))]
    return [complete(*random_grasp(mask, rng), mask, obs.depth, obs.focal)]


def heuristic_grasps(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
    """graspdata.masks' mask heuristic on each object's true mask (centroid, across the short side)."""
    out = []
    for k in objects_to_grasp(obs):
        mask = obs.mask == k
        u, v, theta = mask_heuristic_grasp(mask)
        out.append(complete(u, v, theta, mask, obs.depth, obs.focal))
    return out


def oracle_grasps(obs: Observation, rng: np.random.Generator) -> Iterator[PlanarGrasp]:
    """The label candidates (LabelConfig's count per object) on the true masks, from the clean depth; made
    object by object as they are consumed (the oracle stops at its first success)."""
    for k in objects_to_grasp(obs):
        for pose, opening in candidates(obs.mask == k, obs.clean, obs.camera, rng, LABELS):
            u, v, z, theta, opening_px = pose_to_planar(obs.camera, pose, opening)
            jaw = FINGER_WIDTH * obs.focal / z
            yield PlanarGrasp(u, v, theta, opening_px, jaw, z, 1.0, opening_m=opening, extra={"object": k})


def best_overlap(objects: list[DetectedObject], target: np.ndarray) -> int | None:
    """Index of the detection whose mask has the highest IoU with `target` (None if none overlaps it)."""
    ious = [np.count_nonzero(o.mask & target) / np.count_nonzero(o.mask | target) for o in objects]
    return int(np.argmax(ious)) if ious and max(ious) > 0 else None


def cascade_method(name: str, cascade: Cascade) -> Method:
    def propose(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
        filled = hole_filled(obs.depth)
        target = None if obs.target is None else obs.mask == obs.target
        grasps = cascade(
            obs.rgb, obs.depth, K=obs.camera.K, pose=obs.camera.pose, filled=filled, region=target
        )
        if target is None:
            return grasps
        k = best_overlap(cascade.detected, target)
        return [g for g in grasps if k is not None and g.extra["object"] == k]

    return Method(name, propose)


def peer_method(name: str, peer: Peer) -> Method:
    def propose(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
        top = PEER_PEAKS if obs.target is None else TARGET_PEAKS
        grasps = peer(obs.rgb, obs.depth, K=obs.camera.K, top=top)
        if obs.target is not None:
            h, w = obs.mask.shape
            on = [obs.mask[min(h - 1, round(g.v)), min(w - 1, round(g.u))] == obs.target for g in grasps]
            grasps = [g for g, hit in zip(grasps, on, strict=True) if hit]
        return clear_first(grasps, obs.depth, obs.focal)

    return Method(name, propose)


BASELINE_METHODS: dict[str, Method] = {
    "random": Method("random", random_grasps),
    "heuristic": Method("heuristic", heuristic_grasps),
    "oracle": Method("oracle", oracle_grasps, exhaustive=True, stream="oracle"),
}


def check_bundle(path: Path, kind: str, flag: str) -> Bundle:
    """The bundle at `path`, which must be of `kind` (cascade for --model, generative for --peer)."""
    bundle = Bundle(path)
    if bundle.kind != kind:
        want = "a cascade bundle" if kind == "cascade" else "a peer's (generative) bundle"
        raise GraspDataError(f"{flag} needs {want}, this is a {bundle.kind or 'unknown'} bundle", path)
    return bundle


def peer_names(peers: list[Path]) -> list[str]:
    """Each peer named by its network (ggcnn2, grconvnet); a repeated network gets -2, -3, ..."""
    names: list[str] = []
    for path in peers:
        base = check_bundle(path, "generative", "--peer").generative
        names.append(
            base if base not in names else f"{base}-{sum(n.split('-')[0] == base for n in names) + 1}"
        )
    return names


def load_methods(
    methods: list[str],
    model: Path | None,
    peers: list[Path],
    device: str = "cpu",
    score_threshold: float = 0.5,
) -> list[Method]:
    """The methods of a run, in report order: cascade, centre, unchecked, the peers, random, heuristic, oracle."""
    out = []
    if model is not None and any(m in methods for m in MODEL_METHODS):
        bundle = check_bundle(model, "cascade", "--model")
        full = CascadeOptions(score_threshold=score_threshold)
        for name, options in (
            ("cascade", full),
            ("centre", replace(full, point="centre")),
            ("unchecked", replace(full, points_per_object=1, angles_per_point=1, collision_check=False)),
        ):
            if name in methods:
                out.append(cascade_method(name, Cascade(bundle, device, options)))
    for name, path in zip(peer_names(peers), peers, strict=True):
        out.append(peer_method(name, Peer(check_bundle(path, "generative", "--peer"), device)))
    return out + [BASELINE_METHODS[m] for m in BASELINES if m in methods]
