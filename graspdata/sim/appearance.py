"""Random looks for a scene: table colour and texture, object colours and textures, paper sheets on the table.

The renderer gets each surface's reference colour (`changeVisualShape`, which changes no geometry); textures
are then painted onto the rendered RGB in surface coordinates recovered from the clean depth (the table's
and floor's plane, each object's own frame), scaling the renderer's shading by colour / reference. Sheets of
paper are part of the table's texture: they are no bodies, so they are in no mask and get no grasps, and
depth, masks and labels stay exactly as without them. (PyBullet textures were the alternative: every
`resetSimulation` forgets them and the EGL renderer keeps the memory of each one loaded, 2.6 MB a texture.)
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass, field

import numpy as np

from graspdata.sim.camera import Camera, Frame
from graspdata.sim.textures import KINDS, VARIANTS, Surface
from graspdata.sim.world import FLOOR_DEPTH, World

TILES = {"noise": (0.1, 0.8), "wood": (0.2, 0.8), "checker": (0.15, 0.6), "paper": (0.05, 0.2)}  # m a tile
CONTRAST = {"noise": (0.05, 0.35), "wood": (0.1, 0.4), "checker": (0.2, 0.8), "paper": (0.03, 0.12)}
TABLE_TONES = {
    "board": 0.3,
    "grey": 0.3,
    "colour": 0.3,
    "dark": 0.1,
}  # Cornell's white board, Jacquard's grey
OBJECT_STYLES = ("colour", "dark", "white", "saturated", "textured")
PATCH_STYLES = {"white": 0.5, "colour": 0.25, "printed": 0.25}
MIN_REFERENCE = 0.02  # reference colours are kept above this (painting divides by them)

# (saturation range, value range) of each tone; hue is uniform.
TONES = {
    "board": ((0.0, 0.05), (0.75, 0.97)),
    "grey": ((0.0, 0.06), (0.35, 0.75)),
    "colour": ((0.1, 0.6), (0.2, 0.9)),
    "dark": ((0.0, 0.5), (0.03, 0.2)),
    "white": ((0.0, 0.08), (0.85, 1.0)),
    "saturated": ((0.85, 1.0), (0.6, 1.0)),
    "floor": ((0.0, 0.3), (0.15, 0.6)),
}


@dataclass(frozen=True)
class AppearanceConfig:
    """What looks are drawn from."""

    table_kinds: tuple[str, ...] = KINDS
    object_styles: tuple[str, ...] = OBJECT_STYLES
    patches: tuple[int, int] = (0, 3)  # sheets of paper per scene (inclusive)
    patch_size: tuple[float, float] = (0.06, 0.3)  # m, each side
    patch_spread: float = 0.35  # m: sheet centres lie within this of the table centre


@dataclass(frozen=True)
class Patch:
    """A flat sheet on the table: centre and size (m), rotation (rad) and look."""

    centre: tuple[float, float]
    size: tuple[float, float]
    angle: float
    surface: Surface

    def record(self) -> dict:
        rounded = {"centre": np.round(self.centre, 4).tolist(), "size": np.round(self.size, 4).tolist()}
        return {**rounded, "angle": round(self.angle, 4), "surface": self.surface.record()}


@dataclass
class Look:
    """A scene's drawn appearance; `objects` maps body ids to surfaces (in mask-id order)."""

    table: Surface
    floor: Surface
    objects: dict[int, Surface]
    patches: list[Patch] = field(default_factory=list)

    def record(self) -> dict:
        return {
            "table": self.table.record(),
            "patches": [p.record() for p in self.patches],
            "objects": {str(k): s.record() for k, s in enumerate(self.objects.values(), 1)},
            "floor": self.floor.record(),
        }


def _colour(rng: np.random.Generator, tone: str) -> tuple[float, float, float]:
    (s0, s1), (v0, v1) = TONES[tone]
    rgb = colorsys.hsv_to_rgb(rng.random(), rng.uniform(s0, s1), rng.uniform(v0, v1))
    return tuple(float(c) for c in rgb)


def _textured(rng: np.random.Generator, kind: str, c0: tuple[float, float, float], tone: str) -> Surface:
    """A surface of `kind` from colour c0 to a darker shade of it (checker: toward another colour)."""
    contrast = rng.uniform(*CONTRAST[kind])
    other = np.asarray(_colour(rng, tone)) if kind == "checker" else np.zeros(3)
    c1 = tuple(float(c) for c in np.asarray(c0) + contrast * (other - np.asarray(c0)))
    offset = tuple(float(o) for o in rng.uniform(0, 1, 2))
    return Surface(
        kind, (c0, c1), int(rng.integers(VARIANTS)), rng.uniform(*TILES[kind]), rng.uniform(0, np.pi), offset
    )


def _surface(rng: np.random.Generator, kinds, tone: str) -> Surface:
    kind = str(rng.choice(kinds))
    c0 = _colour(rng, tone)
    return Surface("plain", (c0, c0)) if kind == "plain" else _textured(rng, kind, c0, tone)


def _choice(rng: np.random.Generator, weights: dict[str, float]) -> str:
    p = np.array(list(weights.values()))
    return str(rng.choice(list(weights), p=p / p.sum()))


def _object(rng: np.random.Generator, styles) -> Surface:
    style = str(rng.choice(styles))
    if style == "textured":
        return _textured(rng, str(rng.choice(["noise", "wood", "checker"])), _colour(rng, "colour"), "colour")
    c0 = _colour(rng, style)
    return Surface("plain", (c0, c0))


def _patch(rng: np.random.Generator, config: AppearanceConfig) -> Patch:
    radius, angle = config.patch_spread * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
    centre = (float(radius * np.cos(angle)), float(radius * np.sin(angle)))
    size = tuple(float(s) for s in rng.uniform(*config.patch_size, 2))
    style = _choice(rng, PATCH_STYLES)
    if style == "white":
        surface = _textured(rng, "paper", _colour(rng, "white"), "white")
    elif style == "colour":
        surface = Surface("plain", (c := _colour(rng, "colour"), c))
    else:
        surface = _textured(rng, str(rng.choice(["noise", "checker"])), _colour(rng, "colour"), "saturated")
    return Patch(centre, size, float(rng.uniform(0, np.pi)), surface)


def draw_look(rng: np.random.Generator, config: AppearanceConfig, bodies: list[int]) -> Look:
    """A random look for a table, its floor and the objects `bodies` (mask-id order)."""
    table = _surface(rng, config.table_kinds, _choice(rng, TABLE_TONES))
    floor = _textured(rng, str(rng.choice(["noise", "paper"])), _colour(rng, "floor"), "floor")
    objects = {body: _object(rng, config.object_styles) for body in bodies}
    patches = [
        _patch(rng, config) for _ in range(int(rng.integers(config.patches[0], config.patches[1] + 1)))
    ]
    return Look(table, floor, objects, patches)


def _reference(surface: Surface) -> np.ndarray:
    return np.maximum(surface.reference, MIN_REFERENCE)


def dress(world: World, look: Look, floor: int | None = None) -> None:
    """Give the renderer every surface's reference colour (every visual shape of every body)."""
    bodies = {world.table: look.table, **look.objects}
    if floor is not None:
        bodies[floor] = look.floor
    for body, surface in bodies.items():
        rgba = [*_reference(surface).tolist(), 1.0]
        for shape in world.bc.getVisualShapeData(body):
            world.bc.changeVisualShape(body, shape[1], rgbaColor=rgba)


def paint(
    rgb: np.ndarray, frame: Frame, camera: Camera, world: World, look: Look, floor: int | None = None
) -> np.ndarray:
    """The rendered RGB with every textured surface (and the sheets on the table) painted on."""
    gain = np.ones(rgb.shape, np.float32)
    _paint_plane(gain, frame, camera, (world.table, 0.0), look.table, look.patches)
    if floor is not None:
        _paint_plane(gain, frame, camera, (floor, -FLOOR_DEPTH), look.floor, [])
    for body, surface in look.objects.items():
        if surface.kind != "plain":
            _paint_object(gain, frame, camera, world, body, surface)
    return np.clip(rgb * gain + 0.5, 0, 255).astype(np.uint8)


def _paint_plane(
    gain, frame: Frame, camera: Camera, plane: tuple[int, float], surface: Surface, patches
) -> None:
    """Paint a horizontal surface (body, height): its texture and the sheets on it, in plane coordinates."""
    body, height = plane
    shown = frame.seg == body
    if (surface.kind == "plain" and not patches) or not shown.any():
        return
    x, y = camera.plane_xy(height)
    colour = np.array(surface.colour(x, y), np.float32)
    footprint = frame.depth / np.float32(camera.focal)  # m a pixel covers
    for patch in patches:
        _lay(colour, x, y, footprint, patch)
    np.copyto(gain, colour / _reference(surface).astype(np.float32), where=shown[..., None])


def _lay(colour: np.ndarray, x: np.ndarray, y: np.ndarray, footprint: np.ndarray, patch: Patch) -> None:
    """Blend a sheet into a plane's colour image, its edges antialiased over a pixel."""
    cos, sin = np.cos(patch.angle), np.sin(patch.angle)
    dx, dy = x - patch.centre[0], y - patch.centre[1]
    lx, ly = dx * cos + dy * sin, dy * cos - dx * sin
    inside = np.minimum(patch.size[0] / 2 - np.abs(lx), patch.size[1] / 2 - np.abs(ly))
    rows, cols = np.nonzero(inside > -footprint)
    if len(rows):
        cover = np.clip(0.5 + inside[rows, cols] / footprint[rows, cols], 0, 1)[:, None]
        sheet = patch.surface.colour(lx[rows, cols], ly[rows, cols])
        colour[rows, cols] = (1 - cover) * colour[rows, cols] + cover * sheet


def _paint_object(gain, frame: Frame, camera: Camera, world: World, body: int, surface: Surface) -> None:
    """Texture an object in its own frame, on the two axes that face the camera most."""
    rows, cols = np.nonzero(frame.seg == body)
    points = camera.backproject(cols, rows, frame.depth[rows, cols])
    position, orientation = world.pose(body)
    rotation = np.reshape(world.bc.getMatrixFromQuaternion(orientation.tolist()), (3, 3))
    local = (points - position) @ rotation
    a, b = np.delete(np.arange(3), int(np.argmax(np.abs(rotation.T @ camera.pose[:3, 2]))))
    gain[rows, cols] = surface.colour(local[:, a], local[:, b]) / _reference(surface)
