"""Table-top scenes of the four kinds of the paper's Table III; a generator (seed) reproduces one exactly.

single: one object, random pose. multiple: 2-5 objects, none touching. occluded: one object partly covered
by or leaning on another. cluttered: 5-10 objects dropped as a pile into a box that is then removed (as
ethz-asl/vgn's "pile").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspdata.sim import objects
from graspdata.sim.world import World

KINDS = ("single", "multiple", "occluded", "cluttered")
WORKSPACE = 0.15  # half-size (m) of the square where objects are placed
KEEP = 0.3  # objects settling farther than this from the centre (or below the table) are removed
SETTLE_STEPS = 240
ATTEMPTS = 5


@dataclass
class SceneObject:
    body: int
    name: str


@dataclass
class Scene:
    """The objects of a built scene, in placement order (mask id k is objects[k - 1])."""

    kind: str
    objects: list[SceneObject]


def random_orientation(rng: np.random.Generator) -> list[float]:
    q = rng.normal(size=4)
    return (q / np.linalg.norm(q)).tolist()


def build(world: World, kind: str, rng: np.random.Generator, split: str = "train") -> Scene:
    """Reset the world and build a scene of `kind` from objects of `split`."""
    if kind not in KINDS:
        raise ValueError(f"scene kind must be one of {KINDS}, not {kind!r}")
    builder = {"single": _single, "multiple": _multiple, "occluded": _occluded, "cluttered": _cluttered}[kind]
    world.reset()
    placed = builder(world, rng, objects.catalog(split))
    return Scene(kind, [p for p in placed if _kept(world, p.body)])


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


def _kept(world: World, body: int) -> bool:
    pos = world.pose(body)[0]
    if abs(pos[0]) > KEEP or abs(pos[1]) > KEEP or pos[2] < -0.02:
        world.bc.removeBody(body)
        return False
    return True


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


def _occluded(world: World, rng: np.random.Generator, catalog) -> list[SceneObject]:
    base_spec, top_spec = _pick(rng, catalog, 2)
    base = _drop(world, base_spec, rng.uniform(-0.05, 0.05, 2), rng)
    world.step(SETTLE_STEPS // 2)
    state = world.bc.saveState()
    r = objects.footprint_radius(world, base.body)
    centre = world.pose(base.body)[0][:2]
    for attempt in range(ATTEMPTS):
        world.bc.restoreState(state)
        angle = rng.uniform(0, 2 * np.pi)
        xy = centre + r * rng.uniform(0.3, 0.8) * np.array([np.cos(angle), np.sin(angle)])
        top = _drop(world, top_spec, xy, rng, clearance=world.bc.getAABB(base.body)[1][2] + 0.01)
        world.step(SETTLE_STEPS)
        if world.bc.getContactPoints(base.body, top.body) or attempt == ATTEMPTS - 1:
            break
        world.bc.removeBody(top.body)
    world.bc.removeState(state)
    return [base, top]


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
