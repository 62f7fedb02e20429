"""The object catalogue: pybullet_data's random_urdfs (fixed train/test split by index) and named meshes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet_data

from graspdata.sim.world import World, pybullet

SPLITS = ("train", "test")
RANDOM_URDFS = 1000
RANDOM_SCALE = 0.7  # random_urdfs are ~10 cm blobs; at 0.7 most fit an 85 mm stroke one way or another
# random_urdfs whose mesh is broken: every vertex of 168.obj is NaN, and PyBullet's AABB of it came out as 1.7e30 in
# about one process in six, which dropped it through the table or left it in a pile (docs/capture.md)
BROKEN = frozenset({168})
CATALOG_VERSION = 2  # 2: without BROKEN (capture.json records it, so no capture mixes catalogues)


@dataclass(frozen=True)
class ObjectSpec:
    """A loadable object: its name (the object id in datasets), URDF path in pybullet_data and scale."""

    name: str
    urdf: str
    scale: float = 1.0


# name -> (urdf, scale, split). Named meshes are split by hand so both parts have a few recognisable shapes.
NAMED: dict[str, tuple[str, float, str]] = {
    "duck": ("duck_vhacd.urdf", 0.7, "train"),
    "lego": ("lego/lego.urdf", 1.5, "train"),
    "jenga": ("jenga/jenga.urdf", 1.0, "train"),
    "cube": ("cube_small.urdf", 1.0, "train"),
    "domino": ("domino/domino.urdf", 1.2, "train"),
    "teddy": ("teddy_vhacd.urdf", 0.7, "test"),
    "mug": ("objects/mug.urdf", 0.6, "test"),
    "sphere": ("sphere_small.urdf", 0.9, "test"),
}


def random_urdf(index: int) -> ObjectSpec:
    return ObjectSpec(f"random_urdfs/{index:03d}", f"random_urdfs/{index:03d}/{index:03d}.urdf", RANDOM_SCALE)


def split_of_random(index: int) -> str:
    """Ids ending in 0 are test objects (the split of pybullet_envs' KukaDiverseObjectEnv)."""
    return "test" if index % 10 == 0 else "train"


def catalog(split: str) -> list[ObjectSpec]:
    """Every object of a split, named meshes first, in a fixed order."""
    if split not in SPLITS:
        raise ValueError(f"objects must be one of {SPLITS}, not {split!r}")
    named = [ObjectSpec(name, urdf, scale) for name, (urdf, scale, part) in NAMED.items() if part == split]
    randoms = [random_urdf(i) for i in range(RANDOM_URDFS) if split_of_random(i) == split and i not in BROKEN]
    return named + randoms


def by_name(name: str) -> ObjectSpec:
    """The spec of a named mesh or of 'random_urdfs/NNN'."""
    if name in NAMED:
        urdf, scale, _ = NAMED[name]
        return ObjectSpec(name, urdf, scale)
    prefix = "random_urdfs/"
    if name.startswith(prefix) and name[len(prefix) :].isdigit():
        return random_urdf(int(name[len(prefix) :]))
    raise KeyError(f"unknown object {name!r}")


def load(world: World, spec: ObjectSpec, position, orientation) -> int:
    """Load an object into the world; returns its body id."""
    bc = world.bc
    bc.setAdditionalSearchPath(pybullet_data.getDataPath())
    body = bc.loadURDF(spec.urdf, position, orientation, globalScaling=spec.scale)
    bc.changeDynamics(body, -1, lateralFriction=1.0, spinningFriction=0.001, rollingFriction=0.0001)
    return body


def create_box(world: World, size, position, mass: float = 0.1) -> int:
    """An axis-aligned box of the given full size (m); mass 0 makes it static."""
    bc = world.bc
    half = np.asarray(size, dtype=float) / 2
    shape = bc.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
    visual = bc.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=(0.8, 0.3, 0.2, 1))
    body = bc.createMultiBody(mass, shape, visual, basePosition=position, baseOrientation=(0, 0, 0, 1))
    bc.changeDynamics(body, -1, lateralFriction=1.0)
    return body


def footprint_radius(world: World, body: int) -> float:
    """Half the diagonal of the body's axis-aligned bounding box in the table plane."""
    lo, hi = world.bc.getAABB(body)
    return float(np.hypot(hi[0] - lo[0], hi[1] - lo[1]) / 2)
