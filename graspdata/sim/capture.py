"""Capture one labelled scene: build it, render it and label it by trials, as a raw capture scene to write.

Each scene's randomness comes from (seed, scene index) alone, split into independent streams for the scene,
the camera, the depth noise, the grasp candidates, the appearance and the lighting, so any worker or shard
reproduces any scene. Domain randomisation (graspdata.sim.randomize) is off by default.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from graspdata.rawcapture import RawScene
from graspdata.sim import scenes
from graspdata.sim.camera import CameraConfig, DepthNoise
from graspdata.sim.gripper import Gripper, TrialConfig
from graspdata.sim.labels import LabelConfig, LabelledGrasp, label_scene
from graspdata.sim.randomize import Randomization, SceneRandomizer
from graspdata.sim.world import World

CAPTURE_KINDS = (*scenes.KINDS, "mixed")


def parse_kinds(text: str) -> str:
    """`--kind`: one of CAPTURE_KINDS or a comma-separated list of scene kinds (scenes cycle through them)."""
    parts = text.split(",")
    if text in CAPTURE_KINDS or (len(parts) > 1 and all(p in scenes.KINDS for p in parts)):
        return text
    raise ValueError(
        f"must be one of {', '.join(CAPTURE_KINDS)} or a comma list of scene kinds, not {text!r}"
    )


@dataclass(frozen=True)
class CaptureConfig:
    kind: str = "mixed"
    seed: int = 0
    split: str = "train"
    camera: CameraConfig = field(default_factory=CameraConfig)
    noise: DepthNoise | None = field(default_factory=DepthNoise)
    labels: LabelConfig = field(default_factory=LabelConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    depth_format: str = "png"
    randomize: Randomization = field(default_factory=Randomization)

    def kinds(self) -> tuple[str, ...]:
        """The kinds scenes cycle through: `mixed` is all four, "a,b" those two."""
        return scenes.KINDS if self.kind == "mixed" else tuple(self.kind.split(","))

    def scene_kind(self, index: int) -> str:
        """The kind of scene `index`: the capture cycles through its kinds."""
        kinds = self.kinds()
        return kinds[index % len(kinds)]

    def folder_name(self, index: int) -> str:
        return f"s{self.seed}-{index:06d}-{self.scene_kind(index)}"

    def to_json(self) -> dict:
        """The settings as capture.json records them (no `randomize` entry while no component is on)."""
        record = asdict(self)
        if not self.randomize.components:
            del record["randomize"]
        return record


def streams(seed: int, index: int, count: int = 4) -> list[np.random.Generator]:
    """Independent generators of scene `index`: scene, camera, noise, candidates, then appearance, lighting.

    A capture takes all six; spawning more leaves the first ones as they were.
    """
    children = np.random.SeedSequence([seed, index]).spawn(count)
    return [np.random.default_rng(s) for s in children]


@dataclass
class Captured:
    """A rendered, labelled scene (before it is written)."""

    raw: RawScene
    grasps: list[LabelledGrasp]


def capture_scene(world: World, index: int, config: CaptureConfig) -> Captured:
    """Build, render and label scene `index` of a capture."""
    scene_rng, camera_rng, noise_rng, label_rng, look_rng, light_rng = streams(config.seed, index, 6)
    rngs = {"camera": camera_rng, "noise": noise_rng, "appearance": look_rng, "lighting": light_rng}
    randomizer = SceneRandomizer(world, config.randomize, rngs)
    camera = randomizer.camera(config.camera)
    scene = scenes.build(world, config.scene_kind(index), scene_rng, config.split, camera)
    frame = randomizer.render(camera, [obj.body for obj in scene.objects])
    mask = np.zeros(frame.seg.shape, np.uint16)
    for k, obj in enumerate(scene.objects, 1):
        mask[frame.seg == obj.body] = k
    bodies = scene.bodies()
    gripper = Gripper(world, config.trial)
    gripper.snapshot()
    labels = randomizer.labels(config.labels)
    grasps = label_scene(gripper, camera, mask, frame.depth, bodies, label_rng, labels)
    depth = randomizer.depth(frame.depth, config.noise, camera)
    raw = RawScene(
        rgb=frame.rgb,
        depth=depth,
        mask=mask,
        K=camera.K,
        pose=camera.pose,
        objects={k: obj.name for k, obj in enumerate(scene.objects, 1)},
        params=np.asarray([g.params for g in grasps], np.float64).reshape(-1, 5),
        score=np.asarray([float(g.success) for g in grasps], np.float32),
        positive=np.asarray([g.success for g in grasps], bool),
        instance=np.asarray([g.object for g in grasps], np.int32),
        grasp_extra=[
            {"depth": round(g.depth, 5), "opening_m": round(g.opening_m, 5), "outcome": g.reason}
            for g in grasps
        ],
        scene=_scene_record(world, scene, index, config, randomizer.record),
    )
    return Captured(raw, grasps)


def _scene_record(world: World, scene: scenes.Scene, index: int, config: CaptureConfig, draws: dict) -> dict:
    """scene.json: how the scene was made (and, where randomised, what its components drew)."""
    rows = []
    for k, obj in enumerate(scene.objects, 1):
        pos, orn = world.pose(obj.body)
        rows.append(
            {
                "id": k,
                "name": obj.name,
                "position": np.round(pos, 5).tolist(),
                "orientation": np.round(orn, 6).tolist(),
            }
        )
    record = {
        "kind": scene.kind,
        "seed": config.seed,
        "index": index,
        "split": config.split,
        "renderer": world.renderer,
        "objects": rows,
        "target": scene.target,
        "visible": None if scene.visible is None else round(scene.visible, 4),
    }
    return {**record, "randomization": draws} if config.randomize.components else record
