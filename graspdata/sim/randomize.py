"""Domain randomisation of a capture: four components, each switched on alone, drawn per scene and recorded.

appearance: table, object and floor colours and textures, paper sheets on the table (graspdata.sim.appearance).
lighting: the renderer's light, image colour/exposure jitter and RGB sensor noise (graspdata.sim.lighting).
camera: height, tilt, yaw, field of view and principal point of the view (graspdata.sim.viewpoint).
depth: a structured-light (Kinect v1) sensor model instead of the default DepthNoise (graspdata.sim.sensor).
Each component draws from its own stream of the scene, so switching one on or off changes no other's draws.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from graspdata.sim.appearance import AppearanceConfig, draw_look, dress, paint
from graspdata.sim.camera import Camera, CameraConfig, DepthNoise, Frame
from graspdata.sim.gripper import FINGER_WIDTH, STROKE
from graspdata.sim.labels import LabelConfig
from graspdata.sim.lighting import LightingConfig, draw_light
from graspdata.sim.sensor import StructuredLight
from graspdata.sim.viewpoint import View, ViewConfig, draw_view
from graspdata.sim.world import World

COMPONENTS = ("appearance", "lighting", "camera", "depth")


def parse_components(text: str) -> tuple[str, ...]:
    """`--randomize`: `none`, `all` or a comma list of COMPONENTS (returned in COMPONENTS order)."""
    if text == "none":
        return ()
    if text == "all":
        return COMPONENTS
    parts = text.split(",")
    if not all(p in COMPONENTS for p in parts):
        raise ValueError(f"must be none, all or a comma list of {', '.join(COMPONENTS)}, not {text!r}")
    return tuple(c for c in COMPONENTS if c in parts)


@dataclass(frozen=True)
class Randomization:
    """The components switched on and the ranges of each (all of them recorded in capture.json)."""

    components: tuple[str, ...] = ()
    appearance: AppearanceConfig = field(default_factory=AppearanceConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    camera: ViewConfig = field(default_factory=ViewConfig)
    depth: StructuredLight = field(default_factory=StructuredLight)

    def __contains__(self, component: str) -> bool:
        return component in self.components


class SceneRandomizer:
    """One scene's randomised components, applied around its render; `record` collects what they drew.

    `rngs` holds the scene's camera, noise, appearance and lighting generators.
    """

    def __init__(self, world: World, dr: Randomization, rngs: dict[str, np.random.Generator]):
        self.world, self.dr, self.rngs = world, dr, rngs
        self.record: dict[str, dict] = {}
        self.view: View | None = None
        world.flat_table = "appearance" in dr or "lighting" in dr  # lit as a plane (see World._table_visual)

    def camera(self, base: CameraConfig) -> Camera:
        """The scene's camera: a random view, or `base` with its own jitter."""
        if "camera" not in self.dr:
            return Camera.from_config(base, self.rngs["camera"])
        self.view, camera = draw_view(self.rngs["camera"], base, self.dr.camera)
        self.record["camera"] = self.view.record()
        return camera

    def labels(self, base: LabelConfig) -> LabelConfig:
        """The candidates' settings: a tilted view raises the fingertips' clearance above the table.

        Grasps approach along the optical axis, so with the view tilted by t a fingertip (or a pad corner)
        can sit up to (stroke / 2 + finger width / 2) sin t lower than the grasp centre; without the margin
        many low grasps of a 10-15 degree view hit the table (measured on 6 scenes: 46 of 120 trials
        collided, 15 with the margin, 19 from the plain top-down camera).
        """
        if self.view is None:
            return base
        clearance = base.table_clearance + (STROKE / 2 + FINGER_WIDTH / 2) * float(
            np.sin(np.deg2rad(self.view.tilt))
        )
        self.record["camera"]["table_clearance"] = round(clearance, 5)
        return replace(base, table_clearance=clearance)

    def render(self, camera: Camera, bodies: list[int]) -> Frame:
        """Render the built scene (objects `bodies`, mask-id order): clean depth, randomised RGB."""
        world, dr = self.world, self.dr
        floor = world.add_floor() if "camera" in dr else None  # high, wide views see past the table
        look = light = None
        if "appearance" in dr:
            look = draw_look(self.rngs["appearance"], dr.appearance, bodies)
            dress(world, look, floor)
            self.record["appearance"] = look.record()
        if "lighting" in dr:
            light = draw_light(self.rngs["lighting"], dr.lighting)
            self.record["lighting"] = light.record()
        frame = camera.render(world, None if light is None else light.renderer_args())
        if look is not None:
            frame.rgb = paint(frame.rgb, frame, camera, world, look, floor)
        if light is not None:
            frame.rgb = light.apply(frame.rgb, self.rngs["lighting"])
        return frame

    def depth(self, depth: np.ndarray, noise: DepthNoise | None, camera: Camera) -> np.ndarray:
        """The stored depth: the structured-light model, or `noise` (None: clean)."""
        if "depth" in self.dr:
            out, drawn = self.dr.depth.apply(depth, self.rngs["noise"], camera.K)
            self.record["depth"] = drawn
            return out
        return depth if noise is None else noise.apply(depth, self.rngs["noise"])
