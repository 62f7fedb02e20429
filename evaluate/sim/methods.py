"""What proposes grasps in the simulated trials: every method maps an Observation to PlanarGrasps, best first.

The cascade, its Q-Net ablation (`centre`) and its first-candidate ablation (`unchecked`: no finger check) see
only RGB-D, K and the camera pose; a peer sees RGB-D and K. The cascade, `centre` and the peers try their best
candidate whose fingers can descend (evaluate.grasps.fingers_clear, a depth-image check).
The random and heuristic baselines get the TRUE instance mask (a strong version of them) and finish their
grasp point and angle through evaluate.grasps.complete, the rule every method shares. `heuristic-checked` is the
mask heuristic given the cascade's treatment: 24 candidates per object and the finger check (so each part's
value shows without the confound of the other). The oracle proposes the
simulation-verified label candidates (graspdata.sim.labels) on the true masks from the clean depth, as the
capture labels scenes; it is executed exhaustively (success if any candidate succeeds).

Occluded scenes name a target by a user's click on it (Observation.click). The cascade grasps its own detection
under the click (`pick`: the one whose mask contains it, ties by score; else the nearest), with the detector's
own mask; mask methods the true component under the click; a peer its peak nearest the click. After a failed
attempt, a method first takes off the object lying on the target (`covering`, from depth), then the target.
`cascade-oracle-target` is the cascade given the target's true mask instead (an oracle selection).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from evaluate.baselines import heuristic_candidates, random_grasp
from evaluate.cascade import PROPOSALS, Cascade, CascadeOptions, DetectedObject, hole_filled
from evaluate.grasps import PlanarGrasp, clear_first, complete
from evaluate.peers import Peer
from evaluate.sim.scene import Observation
from graspdata.errors import GraspDataError
from graspdata.masks import mask_heuristic_grasp
from graspdata.sim.gripper import FINGER_WIDTH
from graspdata.sim.labels import LabelConfig, candidates
from graspdata.sim.planar import pose_to_planar
from train.bundle import Bundle

BASELINES = ("random", "heuristic", "heuristic-checked", "oracle")
ORACLE_TARGET = "cascade-oracle-target"  # the cascade with the target's true mask as its selection
MODEL_METHODS = ("cascade", ORACLE_TARGET, "centre", "unchecked")
METHODS = (*MODEL_METHODS, *BASELINES)
TARGET_PEAKS = 20  # grasps a peer ranks in an occluded scene, to find the one nearest the click
PEER_PEAKS = 6  # a peer's best peaks, of which its first with clear fingers is tried (as the cascade's check)
LABELS = LabelConfig()
TOUCH = 3  # px: masks this close touch
EDGE_PIXELS = 10  # a mask touching the target along fewer pixels does not lie on it
COVER_MARGIN = 0.005  # m: a mask whose edge by the target is this much above its surface lies on it

Propose = Callable[[Observation, np.random.Generator], Iterable[PlanarGrasp]]  # best first


@dataclass
class Method:
    """A named grasp proposer; `exhaustive`: execute its proposals in turn until one succeeds (the oracle)."""

    name: str
    propose: Propose
    exhaustive: bool = False
    stream: str = "random"  # the scene's generator it draws from (evaluate.sim.scene.STREAMS)
    kinds: tuple[str, ...] | None = None  # the scene kinds it runs in (None: every kind)

    def runs_in(self, kind: str) -> bool:
        """Whether the method runs in scenes of `kind`."""
        return self.kinds is None or kind in self.kinds


def pick(masks: list[np.ndarray], scores: list[float], click: tuple[int, int]) -> int | None:
    """Index of the mask under the click (the best score among those containing it), else of the mask nearest
    it (ties by score); None without masks."""
    u, v = click

    def distance(i: int) -> tuple[float, float]:
        rows, cols = np.nonzero(masks[i])
        d = float(np.min((cols - u) ** 2 + (rows - v) ** 2)) if rows.size else np.inf
        return d, -scores[i]

    return min(range(len(masks)), key=distance) if masks else None


def _median(depth: np.ndarray, where: np.ndarray) -> float:
    """The median of the seen depth under `where` (NaN if none is seen)."""
    values = depth[where]
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else np.nan


def covering(masks: list[np.ndarray], k: int, depth: np.ndarray) -> list[int]:
    """Indices of the masks lying on mask k, the highest first: each touches it along EDGE_PIXELS or more, and
    its edge there is COVER_MARGIN or more above the median seen surface of mask k (depth is camera_z)."""
    target = masks[k]
    size = 2 * TOUCH + 1
    ring = cv2.dilate(target.astype(np.uint8), np.ones((size, size), np.uint8)).astype(bool) & ~target
    surface = _median(depth, target)
    edges = {j: mask & ring for j, mask in enumerate(masks) if j != k}
    tops = {j: _median(depth, edge) for j, edge in edges.items() if np.count_nonzero(edge) >= EDGE_PIXELS}
    return sorted((j for j, top in tops.items() if top < surface - COVER_MARGIN), key=lambda j: tops[j])


def retrieval_order(masks: list[np.ndarray], scores: list[float], obs: Observation) -> list[int]:
    """Which masks to grasp for the clicked target, in order: the one under the click last, and before it,
    after a failed attempt (obs.attempt > 0), the highest mask lying on it; [] without a click or masks."""
    k = None if obs.click is None else pick(masks, scores, obs.click)
    if k is None:
        return []
    return [*(covering(masks, k, obs.depth)[:1] if obs.attempt else []), k]


def component(mask: np.ndarray, click: tuple[int, int]) -> np.ndarray:
    """The 8-connected component of `mask` under the click."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    u, v = click
    return labels == labels[v, u]


def objects_to_grasp(obs: Observation) -> list[tuple[np.ndarray, bool]]:
    """(true mask, removal) to grasp, in order. Without a target every visible object, the highest first. With
    a target: the true component under the click, after a failed attempt the object lying on it first
    (removal True); nothing without a click."""
    if obs.target is not None:
        if obs.click is None:
            return []
        u, v = obs.click
        clicked = int(obs.mask[v, u])
        masks = [component(obs.mask == clicked, obs.click)]
        masks += [obs.mask == k for k in obs.visible() if k != clicked]
        order = retrieval_order(masks, [1.0] * len(masks), obs)
        return [(masks[i], n < len(order) - 1) for n, i in enumerate(order)]
    visible = obs.visible()
    height = [np.nanpercentile(obs.depth[obs.mask == k], 5) for k in visible]  # camera_z: the highest first
    return [(obs.mask == visible[i], False) for i in np.argsort(height, kind="stable")]


def _marked(g: PlanarGrasp, removal: bool) -> PlanarGrasp:
    """The grasp, marked as taking off an object that lies on the target (or not)."""
    g.extra["removal"] = removal
    return g


def random_grasps(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
    """A random pixel of a random object's true mask (the first to grasp with a target) and a random angle."""
    objects = objects_to_grasp(obs)
    if not objects:
        return []
    mask, removal = objects[0 if obs.target is not None else int(rng.integers(len(objects)))]
    return [_marked(complete(*random_grasp(mask, rng), mask, obs.depth, obs.focal), removal)]


def heuristic_grasps(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
    """graspdata.masks' mask heuristic on each object's true mask (centroid, across the short side)."""
    out = []
    for mask, removal in objects_to_grasp(obs):
        u, v, theta = mask_heuristic_grasp(mask)
        out.append(_marked(complete(u, v, theta, mask, obs.depth, obs.focal), removal))
    return out


def checked_heuristic_grasps(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
    """Per object, the first of the heuristic's 24 candidates whose fingers can descend (the cascade's check)."""
    out = []
    for mask, removal in objects_to_grasp(obs):
        grasps = [complete(u, v, t, mask, obs.depth, obs.focal) for u, v, t in heuristic_candidates(mask)]
        if grasps:
            out.append(_marked(clear_first(grasps, obs.depth, obs.focal)[0], removal))
    return out


def oracle_grasps(obs: Observation, rng: np.random.Generator) -> Iterator[PlanarGrasp]:
    """The label candidates (LabelConfig's count per object) on the true masks, from the clean depth; made
    object by object as they are consumed (the oracle stops at its first success)."""
    for mask, removal in objects_to_grasp(obs):
        for pose, opening in candidates(mask, obs.clean, obs.camera, rng, LABELS):
            u, v, z, theta, opening_px = pose_to_planar(obs.camera, pose, opening)
            jaw = FINGER_WIDTH * obs.focal / z
            extra = {"removal": removal}
            yield PlanarGrasp(u, v, theta, opening_px, jaw, z, 1.0, opening_m=opening, extra=extra)


def best_overlap(objects: list[DetectedObject], target: np.ndarray) -> int | None:
    """Index of the detection whose mask has the highest IoU with `target` (None if none overlaps it)."""
    ious = [np.count_nonzero(o.mask & target) / np.count_nonzero(o.mask | target) for o in objects]
    return int(np.argmax(ious)) if ious and max(ious) > 0 else None


def cascade_method(name: str, cascade: Cascade) -> Method:
    """The cascade on RGB-D alone; with a target, the grasps of its own detections in retrieval order."""

    def propose(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
        filled = hole_filled(obs.depth)
        grasps = cascade(obs.rgb, obs.depth, K=obs.camera.K, pose=obs.camera.pose, filled=filled)
        if obs.target is None:
            return grasps
        detected = cascade.detected
        order = retrieval_order([o.mask for o in detected], [o.score for o in detected], obs)
        by_object = {g.extra["object"]: g for g in grasps}
        return [_marked(by_object[k], n < len(order) - 1) for n, k in enumerate(order)]

    return Method(name, propose)


def oracle_target_method(name: str, cascade: Cascade) -> Method:
    """The cascade with the target's true mask as its selection (an oracle): every detection is cut to it and
    the one overlapping it best (IoU) is grasped. It runs in occluded scenes only."""

    def propose(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
        target = obs.mask == obs.target
        filled = hole_filled(obs.depth)
        grasps = cascade(
            obs.rgb, obs.depth, K=obs.camera.K, pose=obs.camera.pose, filled=filled, region=target
        )
        k = best_overlap(cascade.detected, target)
        return [g for g in grasps if k is not None and g.extra["object"] == k]

    return Method(name, propose, kinds=("occluded",))


def peer_method(name: str, peer: Peer) -> Method:
    """A peer's best grasps, those with clear fingers first; with a target, its grasps nearest the click first."""

    def propose(obs: Observation, rng: np.random.Generator) -> list[PlanarGrasp]:
        if obs.target is None:
            return clear_first(peer(obs.rgb, obs.depth, K=obs.camera.K, top=PEER_PEAKS), obs.depth, obs.focal)
        if obs.click is None:
            return []
        u, v = obs.click
        grasps = peer(obs.rgb, obs.depth, K=obs.camera.K, top=TARGET_PEAKS)
        return sorted(grasps, key=lambda g: (g.u - u) ** 2 + (g.v - v) ** 2)

    return Method(name, propose)


BASELINE_METHODS: dict[str, Method] = {
    "random": Method("random", random_grasps),
    "heuristic": Method("heuristic", heuristic_grasps),
    "heuristic-checked": Method("heuristic-checked", checked_heuristic_grasps),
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
    proposals: int = 0,
    second_look: int = PROPOSALS,
) -> list[Method]:
    """The methods of a run, in report order: cascade, cascade-oracle-target, centre, unchecked, the peers,
    random, heuristic, heuristic-checked, oracle."""
    out = []
    if model is not None and any(m in methods for m in MODEL_METHODS):
        bundle = check_bundle(model, "cascade", "--model")
        full = CascadeOptions(score_threshold=score_threshold, proposals=proposals, second_look=second_look)
        for name, options, make in (
            ("cascade", full, cascade_method),
            (ORACLE_TARGET, full, oracle_target_method),
            ("centre", replace(full, point="centre"), cascade_method),
            (
                "unchecked",
                replace(full, points_per_object=1, angles_per_point=1, collision_check=False),
                cascade_method,
            ),
        ):
            if name in methods:
                out.append(make(name, Cascade(bundle, device, options)))
    for name, path in zip(peer_names(peers), peers, strict=True):
        out.append(peer_method(name, Peer(check_bundle(path, "generative", "--peer"), device)))
    return out + [BASELINE_METHODS[m] for m in BASELINES if m in methods]
