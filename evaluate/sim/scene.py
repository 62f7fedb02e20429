"""A seeded evaluation scene of test objects: built, rendered by the jittered capture camera with depth noise.

Scene `index` of kind K draws everything from (seed, K, index), one independent generator per use (scene,
camera, noise, the random baseline, the oracle's candidates, the user's click on an occluded target) and per
attempt, as graspdata.sim.capture's `streams` does for a capture; so any worker reproduces any scene, and every
method sees the same renders and the same clicks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from graspdata.sim import objects, scenes
from graspdata.sim.camera import Camera, CameraConfig, DepthNoise
from graspdata.sim.gripper import Gripper, TrialConfig
from graspdata.sim.labels import LabelConfig
from graspdata.sim.world import World

KIND_IDS = {kind: i for i, kind in enumerate(scenes.KINDS)}
STREAMS = ("scene", "camera", "noise", "random", "oracle", "click")
CLICK_MARGIN = 4  # px: a click lies this far inside the target's visible part (where that is wide enough)
MIN_PIXELS = LabelConfig().min_pixels  # objects with fewer visible pixels are not offered to mask methods
SETTLE_STEPS = scenes.SETTLE_STEPS  # after an attempt of a clutter round, the pile comes to rest


@dataclass(frozen=True)
class SceneKey:
    kind: str
    index: int
    seed: int

    def rng(self, stream: str, attempt: int = 0) -> np.random.Generator:
        """The generator of one use (`stream`) at one attempt of this scene."""
        entropy = [self.seed, KIND_IDS[self.kind], self.index]
        return np.random.default_rng(
            np.random.SeedSequence(entropy, spawn_key=(STREAMS.index(stream), attempt))
        )


@dataclass(frozen=True)
class SceneConfig:
    """The capture camera (jittered per scene), its depth noise, the trial and the size of a clutter round."""

    camera: CameraConfig = field(default_factory=lambda: CameraConfig().jittered())
    noise: DepthNoise | None = field(default_factory=DepthNoise)
    trial: TrialConfig = field(default_factory=TrialConfig)
    objects_per_round: int = 5


@dataclass
class Observation:
    """One render as the methods get it: RGB, noisy depth (NaN holes), the clean depth (the oracle's labels
    use it, as the capture's do), the true instance mask (mask id k = scene object k), the true camera; in an
    occluded scene the target's mask id (for judging and the oracle selection only), the user's click on it
    (u, v), and the attempt at it this render is for (0: the first; later ones follow failed attempts)."""

    rgb: np.ndarray
    depth: np.ndarray
    clean: np.ndarray
    mask: np.ndarray
    camera: Camera
    target: int | None = None
    click: tuple[int, int] | None = None
    attempt: int = 0

    @property
    def focal(self) -> float:
        return self.camera.focal

    def visible(self) -> list[int]:
        """Mask ids of the objects with at least MIN_PIXELS pixels in view."""
        ids, counts = np.unique(self.mask[self.mask > 0], return_counts=True)
        return [int(k) for k, n in zip(ids, counts, strict=True) if n >= MIN_PIXELS]


@dataclass
class Stage:
    """A built scene in its world: the camera, the gripper and the objects still on the table."""

    world: World
    key: SceneKey
    config: SceneConfig
    scene: scenes.Scene
    camera: Camera
    gripper: Gripper
    bodies: dict[int, int]  # mask id -> body id, for the objects still in the scene
    rest: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # each object's pose as built

    def observe(self, attempt: int = 0) -> Observation:
        """Render the scene as it is now; depth noise and the click on the target drawn for this attempt."""
        frame = self.camera.render(self.world)
        mask = np.zeros(frame.seg.shape, np.uint16)
        for k, body in self.bodies.items():
            mask[frame.seg == body] = k
        noise = self.config.noise
        depth = frame.depth if noise is None else noise.apply(frame.depth, self.key.rng("noise", attempt))
        target = self.scene.target
        click = None if target is None else draw_click(mask == target, self.key.rng("click", attempt))
        return Observation(frame.rgb, depth, frame.depth, mask, self.camera, target, click, attempt)

    def mask_id(self, body: int) -> int | None:
        return next((k for k, b in self.bodies.items() if b == body), None)

    def name(self, k: int) -> str:
        return self.scene.objects[k - 1].name

    def remove(self, k: int) -> None:
        """Take object k out of the world (a grasped object leaves the scene)."""
        self.world.bc.removeBody(self.bodies.pop(k))

    def restart(self) -> None:
        """The scene as built, in a fresh simulation: its objects reloaded at rest where the build left them.
        Every method's round starts from here, so none inherits the solver caches of the rounds before it (a
        restored PyBullet state keeps them), and the scene is built once (its drop and settling cost 0.3-0.4 s, more
        for an occluded scene's retries)."""
        self.world.reset()
        for obj, (position, orientation) in zip(self.scene.objects, self.rest, strict=True):
            obj.body = objects.load(
                self.world, objects.by_name(obj.name), position.tolist(), orientation.tolist()
            )
            # the pose read was the centre of mass's; loadURDF put the link frame there (the teddy's lie 9 cm apart)
            self.world.bc.resetBasePositionAndOrientation(obj.body, position.tolist(), orientation.tolist())
        self.bodies = self.scene.bodies()
        self.gripper = Gripper(self.world, self.config.trial)
        self.gripper.snapshot()

    def settle(self) -> None:
        """After an attempt: park the gripper, let the pile come to rest, drop objects that left the table."""
        self.gripper.snapshot()
        self.world.step(SETTLE_STEPS)
        for k in [k for k, body in self.bodies.items() if not on_table(self.world, body)]:
            self.remove(k)
        self.gripper.snapshot()


def draw_click(visible: np.ndarray, rng: np.random.Generator) -> tuple[int, int] | None:
    """A user's click (u, v) on an object's visible pixels: drawn among those at least CLICK_MARGIN px inside
    its edge (the image border counts as one), or among its innermost ones where none is; None if none shows."""
    if not visible.any():
        return None
    inside = cv2.distanceTransform(np.pad(visible, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    rows, cols = np.nonzero(inside >= min(CLICK_MARGIN, inside.max()))
    i = int(rng.integers(len(rows)))
    return int(cols[i]), int(rows[i])


def on_table(world: World, body: int) -> bool:
    """Whether a body rests within the scene builders' KEEP of the table centre, not below the table."""
    x, y, z = world.pose(body)[0]
    return abs(x) <= scenes.KEEP and abs(y) <= scenes.KEEP and z >= -0.02


def stage(world: World, key: SceneKey, config: SceneConfig) -> Stage:
    """Build scene `key` of test objects (a clutter round keeps its first objects_per_round objects)."""
    camera = Camera.from_config(config.camera, key.rng("camera"))
    scene = scenes.build(world, key.kind, key.rng("scene"), "test", camera)
    if key.kind == "cluttered":
        _trim(world, scene, config.objects_per_round)
    gripper = Gripper(world, config.trial)
    gripper.snapshot()
    rest = [world.pose(obj.body) for obj in scene.objects]
    return Stage(world, key, config, scene, camera, gripper, scene.bodies(), rest)


def _trim(world: World, scene: scenes.Scene, count: int) -> None:
    """Keep the first `count` objects dropped into the pile (the ones below); the pile settles again."""
    if len(scene.objects) <= count:
        return
    for obj in scene.objects[count:]:
        world.bc.removeBody(obj.body)
    world.step(SETTLE_STEPS)
    kept = scene.objects[:count]
    for obj in [o for o in kept if not on_table(world, o.body)]:
        world.bc.removeBody(obj.body)
    scene.objects = [o for o in kept if o.body in world.bodies()]
