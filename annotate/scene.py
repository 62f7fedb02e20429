"""What the annotator draws, without viser: the image plane's frame, rectangle outlines, overlays, picking.

The image lies in the world plane z = 0 with column u along +x and row v along +y, one world unit per
`scale` pixels; the camera looks at it from -z with up = -y, so the picture is upright on screen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from annotate.model import Grasp, params_of
from graspdata.geometry import params_to_corners
from graspdata.preview import depth_panel

POSITIVE = (0, 190, 0)
NEGATIVE = (230, 0, 0)
AXIS = (0, 230, 255)
SELECTED = (255, 0, 200)
PROPOSED = (255, 170, 0)  # a model's proposal (dashed)
PROPOSED_NEXT = (255, 255, 255)  # the proposal the keys act on
QUALITY = np.array([255, 220, 0], np.float32)
LIFT = -1e-3  # how far drawings sit in front of the image (toward the camera)


@dataclass(frozen=True)
class ImageFrame:
    """Pixel <-> world coordinates of an image of `size` (H, W)."""

    size: tuple[int, int]

    @property
    def scale(self) -> float:
        return float(max(self.size))

    @property
    def extent(self) -> tuple[float, float]:
        """(width, height) of the image in world units."""
        h, w = self.size
        return w / self.scale, h / self.scale

    @property
    def origin(self) -> tuple[float, float, float]:
        """World position of pixel (0, 0): drawings in pixel units use it with scale 1 / `scale`."""
        return (*self.world(0.0, 0.0)[:2], LIFT)

    def world(self, u: float, v: float, z: float = 0.0) -> np.ndarray:
        h, w = self.size
        return np.array([(u + 0.5 - w / 2) / self.scale, (v + 0.5 - h / 2) / self.scale, z])

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        h, w = self.size
        return x * self.scale + w / 2 - 0.5, y * self.scale + h / 2 - 0.5

    def hit(self, origin, direction) -> tuple[float, float] | None:
        """The pixel a ray meets on the image plane (None when it runs parallel to it)."""
        o, d = np.asarray(origin, float), np.asarray(direction, float)
        if abs(d[2]) < 1e-12:
            return None
        p = o + d * (-o[2] / d[2])
        return self.pixel(p[0], p[1])

    def towards(self, eye, point) -> tuple[float, float] | None:
        """The pixel seen through `point` from `eye` (a drag point on a camera-aligned plane)."""
        eye, point = np.asarray(eye, float), np.asarray(point, float)
        return self.hit(eye, point - eye)

    def pose(self, g: Grasp) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """Position and orientation (wxyz) of a rectangle's frame: x along the closing axis."""
        phi = -g.theta  # counter-clockwise on screen is clockwise about +z (v points down)
        return self.world(g.cx, g.cy, 2 * LIFT), (math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2))

    def unpose(self, position, wxyz) -> tuple[float, float, float]:
        """(cx, cy, theta) of a rectangle frame at this pose (rotation read about z only)."""
        w, x, y, z = (float(c) for c in wxyz)
        phi = math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
        cx, cy = self.pixel(float(position[0]), float(position[1]))
        return cx, cy, -phi


def corners(grasps: list[Grasp] | tuple[Grasp, ...]) -> np.ndarray:
    """(M, 4, 2) corners drawn from the rectangles' parameters."""
    return params_to_corners(params_of(grasps))


def outline(grasps, colours=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Line segments (points (K, 2, 3) in pixel units, colours (K, 2, 3)) per layer: edges, fingers, axis.

    The fingers are the jaw edges p1p2 and p3p0; the axis joins their middles.
    """
    if colours is None:
        colours = [POSITIVE if g.positive else NEGATIVE for g in grasps]
    c = corners(grasps)
    layers = {
        "edges": np.stack([c[:, [0, 1]], c[:, [2, 3]]], axis=1),
        "fingers": np.stack([c[:, [1, 2]], c[:, [3, 0]]], axis=1),
        "axis": ((c[:, [0, 1]] + c[:, [3, 2]]) / 2)[:, None],
    }
    out = {}
    for name, seg in layers.items():
        points = np.concatenate([seg, np.zeros((*seg.shape[:3], 1))], axis=-1).reshape(-1, 2, 3)
        colour = AXIS if name == "axis" else None
        rgb = np.asarray([colour or col for col in colours for _ in range(seg.shape[1])], np.uint8)
        out[name] = (points.astype(np.float32), np.repeat(rgb.reshape(-1, 1, 3), 2, axis=1))
    return out


def dashed(params: np.ndarray, colours, dash: float = 6.0) -> tuple[np.ndarray, np.ndarray]:
    """Dashed outlines of rectangles (M, 5): segments (K, 2, 3) in pixel units and colours (K, 2, 3)."""
    points, rgb = [], []
    for c, colour in zip(
        params_to_corners(np.asarray(params, np.float64).reshape(-1, 5)), colours, strict=True
    ):
        for a, b in zip(c, np.roll(c, -1, axis=0), strict=True):
            n = max(1, int(np.hypot(*(b - a)) // (2 * dash)))
            t = np.linspace(0.0, 1.0, 2 * n + 1)[:-1].reshape(-1, 2)  # dash, gap, dash, gap, ...
            ends = a + (b - a) * t[..., None]  # (n, 2, 2): each dash's two ends
            points.append(ends)
            rgb += [colour] * len(ends)
    if not points:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8)
    flat = np.concatenate(points)
    seg = np.concatenate([flat, np.zeros((*flat.shape[:2], 1))], axis=-1).astype(np.float32)
    return seg, np.repeat(np.asarray(rgb, np.uint8).reshape(-1, 1, 3), 2, axis=1)


def local_outline(g: Grasp) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The layers of one rectangle in its own frame (centre at 0, closing axis along +x), pixel units."""
    return outline([Grasp(0.0, 0.0, 0.0, g.opening, g.jaw, g.positive)], [SELECTED])


def cross(u: float, v: float, size: float) -> np.ndarray:
    """Two segments marking a point, pixel units."""
    return np.array([[[u - size, v, 0], [u + size, v, 0]], [[u, v - size, 0], [u, v + size, 0]]], np.float32)


def picture(rgb: np.ndarray, depth: np.ndarray | None, quality: np.ndarray | None) -> np.ndarray:
    """What the image shows: RGB, or depth as colours when given; quality blended on top when given."""
    base = rgb if depth is None else depth_panel(depth)[..., ::-1]
    if quality is None:
        return np.ascontiguousarray(base)
    out = base.astype(np.float32)
    mask = quality > 0
    out[mask] = 0.45 * out[mask] + 0.55 * QUALITY
    return out.astype(np.uint8)


def pick(grasps, u: float, v: float, tolerance: float = 3.0) -> int | None:
    """Index of the smallest rectangle containing pixel (u, v) (within `tolerance` px of it), else None."""
    best, best_area = None, math.inf
    for k, c in enumerate(corners(grasps)):
        contour = c.astype(np.float32).reshape(-1, 1, 2)
        if cv2.pointPolygonTest(contour, (float(u), float(v)), True) >= -tolerance:
            area = grasps[k].opening * grasps[k].jaw
            if area < best_area:
                best, best_area = k, area
    return best
