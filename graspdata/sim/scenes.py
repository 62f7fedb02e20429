"""Table-top scenes of the four kinds of the paper's Table III; a generator (seed) reproduces one exactly.

single: one object, random pose. multiple: 2-5 objects, none touching. occluded: a target object with
another set down on it that hides 20-70% of the target's silhouette from the camera (measured from rendered
instance masks). cluttered: 5-10 objects dropped as a pile into a box that is then removed (as
ethz-asl/vgn's "pile").
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from graspdata.sim import objects
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.world import APART, World

KINDS = ("single", "multiple", "occluded", "cluttered")
WORKSPACE = 0.15  # half-size (m) of the square where objects are placed
KEEP = 0.3  # objects settling farther than this from the centre (or below the table) are removed
SETTLE_STEPS = 240
ATTEMPTS = 5
COVERED = (0.2, 0.7)  # share of the target's silhouette an occluded scene hides from the camera
TARGETS, OCCLUDERS = 6, 4  # occluded scenes try up to 6 targets with up to 4 occluders each
MEASURE_WIDTH = 320  # px: visibility is rendered at this width (the camera's pose and field of view)
PLACING_DAMPING = 3.0  # 1/s: the occluder is set down gently, then must stay put with the normal damping
DAMPING = float(np.float32(0.04))  # PyBullet's default linear and angular damping (0.04f), restored exactly
STILL = 0.002  # m an object of an occluded scene may move in its last half second of settling


@dataclass
class SceneObject:
    body: int
    name: str


@dataclass
class Scene:
    """The objects of a built scene, in placement order (mask id k is objects[k - 1]).

    Occluded scenes name their `target` (mask id of the covered object) and the `visible` fraction of its
    silhouette the camera sees (1 - covered); other kinds leave both None.
    """

    kind: str
    objects: list[SceneObject]
    target: int | None = None
    visible: float | None = None

    def bodies(self) -> dict[int, int]:
        """Mask id -> body id of every object."""
        return {k: obj.body for k, obj in enumerate(self.objects, 1)}


def random_orientation(rng: np.random.Generator) -> list[float]:
    q = rng.normal(size=4)
    return (q / np.linalg.norm(q)).tolist()


def build(
    world: World, kind: str, rng: np.random.Generator, split: str = "train", camera: Camera | None = None
) -> Scene:
    """Reset the world and build a scene of `kind` from objects of `split`.

    `camera` is the view an occluded scene hides its target from (default: the nominal CameraConfig()
    camera looking straight down); the other kinds do not use it.
    """
    if kind not in KINDS:
        raise ValueError(f"scene kind must be one of {KINDS}, not {kind!r}")
    world.reset()
    catalog = objects.catalog(split)
    if kind == "occluded":
        view = (camera or Camera.from_config(CameraConfig())).resized(MEASURE_WIDTH)
        return _occluded(world, rng, catalog, view)
    placed = {"single": _single, "multiple": _multiple, "cluttered": _cluttered}[kind](world, rng, catalog)
    return Scene(kind, [p for p in placed if _kept(world, p.body)])


def visible_fraction(world: World, camera: Camera, body: int, occluders: list[int]) -> float:
    """Share of `body`'s silhouette that `camera` sees with `occluders` in place, against it rendered alone.

    The occluders are moved far away for the second render; the world is restored exactly afterwards.
    """
    seen = np.count_nonzero(camera.render(world).seg == body)
    state = world.bc.saveState()
    for i, other in enumerate(occluders, 1):
        world.bc.resetBasePositionAndOrientation(other, [-APART * i, -APART, APART], [0, 0, 0, 1])
    alone = np.count_nonzero(camera.render(world).seg == body)
    world.restore(state)
    world.bc.removeState(state)
    return seen / alone if alone else 0.0


def _pick(rng: np.random.Generator, catalog: list[objects.ObjectSpec], n: int) -> list[objects.ObjectSpec]:
    return [catalog[i] for i in rng.choice(len(catalog), size=n, replace=False)]


def _drop(
    world: World, spec: objects.ObjectSpec, xy, rng: np.random.Generator, clearance: float = 0.005
) -> SceneObject:
    """Load an object at a random orientation with its lowest point `clearance` above the table."""
    body = objects.load(world, spec, [xy[0], xy[1], 0.5], random_orientation(rng))
    lift_to(world, body, clearance)
    return SceneObject(body, spec.name)


def lift_to(world: World, body: int, bottom: float) -> None:
    """Move a body vertically so that its bounding box starts at height `bottom`."""
    pos, orn = world.pose(body)
    lo = world.bc.getAABB(body)[0]
    world.bc.resetBasePositionAndOrientation(body, [pos[0], pos[1], pos[2] - lo[2] + bottom], orn.tolist())


def _inside(world: World, body: int) -> bool:
    """Whether a body lies within KEEP of the table centre, not below the table."""
    pos = world.pose(body)[0]
    return abs(pos[0]) <= KEEP and abs(pos[1]) <= KEEP and pos[2] >= -0.02


def _kept(world: World, body: int) -> bool:
    """Whether a body is `_inside`; one that is not is removed."""
    if _inside(world, body):
        return True
    world.bc.removeBody(body)
    return False


def _single(world: World, rng: np.random.Generator, catalog) -> list[SceneObject]:
    placed = [_drop(world, _pick(rng, catalog, 1)[0], rng.uniform(-0.08, 0.08, 2), rng)]
    world.step(SETTLE_STEPS)
    return placed


def _multiple(world: World, rng: np.random.Generator, catalog) -> list[SceneObject]:
    specs = _pick(rng, catalog, int(rng.integers(2, 6)))
    for attempt in range(ATTEMPTS):
        placed = _spread(world, specs, rng)
        world.step(SETTLE_STEPS)
        if not _any_touching(world, placed) or attempt == ATTEMPTS - 1:
            return placed
        for p in placed:
            world.bc.removeBody(p.body)
    raise AssertionError("unreachable")


def _spread(world: World, specs, rng: np.random.Generator) -> list[SceneObject]:
    """Place objects at random spots whose footprints keep 1 cm apart (rejection sampling)."""
    placed, discs = [], []
    for spec in specs:
        obj = _drop(world, spec, (0.0, 0.0), rng)
        r = objects.footprint_radius(world, obj.body)
        for _ in range(100):
            xy = rng.uniform(-WORKSPACE, WORKSPACE, 2)
            if all(np.hypot(*(xy - c)) >= r + rc + 0.01 for c, rc in discs):
                break
        pos, orn = world.pose(obj.body)
        world.bc.resetBasePositionAndOrientation(obj.body, [xy[0], xy[1], pos[2]], orn.tolist())
        placed.append(obj)
        discs.append((xy, r))
    return placed


def _any_touching(world: World, placed: list[SceneObject]) -> bool:
    bodies = [p.body for p in placed]
    return any(world.bc.getContactPoints(a, b) for i, a in enumerate(bodies) for b in bodies[i + 1 :])


def _occluded(world: World, rng: np.random.Generator, catalog, view: Camera) -> Scene:
    """A target on the table and an occluder set down on it, hiding COVERED of the target from `view`.

    Tries up to OCCLUDERS occluders on each of up to TARGETS targets and keeps the first placement that
    covers the target within COVERED with both objects at rest; when none does, keeps the last and warns.
    """
    for t in range(TARGETS):
        if t:
            world.reset()
        scene, ok = _cover(world, rng, catalog, view)
        if ok:
            return scene
    target, top = (p.body for p in scene.objects)
    scene.visible = visible_fraction(world, view, target, [top])
    warnings.warn(
        f"occluded scene: no placement in {TARGETS * OCCLUDERS} tries hid {COVERED[0]:.0%}-{COVERED[1]:.0%} "
        f"of the target at rest; kept the last ({scene.visible:.0%} visible)",
        RuntimeWarning,
        stacklevel=3,
    )
    kept = [p for p in scene.objects if _kept(world, p.body)]
    return scene if len(kept) == 2 else Scene("occluded", kept)


def _cover(world: World, rng: np.random.Generator, catalog, view: Camera) -> tuple[Scene, bool]:
    """A target settled on the table, then occluders set down on it in turn until one covers it as wanted.

    Returns the scene of the last try and whether it qualifies (COVERED hidden, everything at rest).
    """
    target = _drop(world, _pick(rng, catalog, 1)[0], rng.uniform(-0.05, 0.05, 2), rng)
    world.step(SETTLE_STEPS // 2)
    others = [spec for spec in catalog if spec.name != target.name]
    state = world.bc.saveState()
    for attempt in range(OCCLUDERS):
        top_of_target = world.bc.getAABB(target.body)[1][2]
        top = _drop(
            world, _pick(rng, others, 1)[0], _over(world, target.body, rng), rng, top_of_target + 0.003
        )
        scene = Scene("occluded", [target, top], 1)
        if _set_down(world, [target.body, top.body]) and world.bc.getContactPoints(target.body, top.body):
            scene.visible = visible_fraction(world, view, target.body, [top.body])
        ok = hides(scene)
        if ok or attempt == OCCLUDERS - 1:
            break
        world.bc.removeBody(top.body)
        world.restore(state)
    world.bc.removeState(state)
    return scene, ok


def hides(scene: Scene) -> bool:
    """Whether a scene's target is covered within COVERED (an occluded scene that occludes)."""
    return scene.visible is not None and 1 - COVERED[1] <= scene.visible <= 1 - COVERED[0]


def _over(world: World, body: int, rng: np.random.Generator) -> np.ndarray:
    """A point above `body`'s footprint: within half its footprint radius of its centre."""
    radius = objects.footprint_radius(world, body) * rng.uniform(0.0, 0.5)
    angle = rng.uniform(0, 2 * np.pi)
    return world.pose(body)[0][:2] + radius * np.array([np.cos(angle), np.sin(angle)])


def _set_down(world: World, bodies: list[int]) -> bool:
    """Settle gently (heavy damping), then with the normal damping; True if the bodies end at rest."""
    for damping, steps in ((PLACING_DAMPING, SETTLE_STEPS), (DAMPING, SETTLE_STEPS // 2)):
        for body in bodies:
            world.bc.changeDynamics(body, -1, linearDamping=damping, angularDamping=damping)
        world.step(steps)
    before = [world.pose(b)[0] for b in bodies]
    world.step(SETTLE_STEPS // 2)
    moved = max(np.linalg.norm(world.pose(b)[0] - p) for b, p in zip(bodies, before, strict=True))
    on_table = all(_inside(world, b) for b in bodies)
    return bool(moved <= STILL and on_table)


def _cluttered(world: World, rng: np.random.Generator, catalog) -> list[SceneObject]:
    walls = _box(world, inner=0.24, height=0.15)
    placed = []
    for i, spec in enumerate(_pick(rng, catalog, int(rng.integers(5, 11)))):
        obj = _drop(world, spec, rng.uniform(-0.07, 0.07, 2), rng, clearance=0.12 + 0.02 * i)
        placed.append(obj)
        world.step(60)
    world.step(SETTLE_STEPS // 2)
    for wall in walls:
        world.bc.removeBody(wall)
    world.step(SETTLE_STEPS)
    return placed


def _box(world: World, inner: float, height: float, thickness: float = 0.02) -> list[int]:
    """Four static walls around the table centre."""
    half = inner / 2 + thickness / 2
    span = inner + 2 * thickness
    sides = [((span, thickness, height), (0, half)), ((span, thickness, height), (0, -half))]
    sides += [((thickness, span, height), (half, 0)), ((thickness, span, height), (-half, 0))]
    return [objects.create_box(world, size, (x, y, height / 2), mass=0) for size, (x, y) in sides]
