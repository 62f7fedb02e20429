"""From a grasp point and closing angle on an object's mask to a whole grasp, the same way for every method.

The cascade, the baselines and the peers all finish their grasps here, with the rules the simulated labeller
used for the training labels (graspdata.sim.labels): the centre moves to the middle of the object's chord along
the closing axis under a finger band; the opening is that chord plus the gripper margin (capped at the
stroke); the fingertips reach `grasp_depth` below the highest point between the fingers, and stay above the
surface the object stands on. Without a metric camera (Cornell, Jacquard: K unknown) every length is in
pixels: the opening is the one the method measured or learned (the cascade: Q-Net's opening channel; else
1.2 times the chord), the jaw `jaw_ratio` times it (the cascade: the median of its training grasps), and the
depth rule is the same (depths stay metric). The finger check then takes the image's scale from the jaw,
which stands for the finger's width (FINGER_WIDTH).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from graspdata.masks import bounds, pixels
from graspdata.sim.gripper import FINGER_WIDTH, STROKE
from graspdata.sim.labels import LabelConfig, span

LABELS = LabelConfig()
RING = (5, 25)  # px: the ring around an object whose far depths give the surface it stands on
FINGER_THICKNESS = 0.01  # m along the closing axis (graspdata/sim/assets/gripper_2f85.urdf)
CLEARANCE = 0.003  # m: a footprint pixel this far above a part's lowest face blocks it (depth noise ~2 mm)
BLOCKED = 0.02  # a part is blocked when this fraction of its footprint's seen pixels is above it
MARGIN = 0.003  # m each footprint is grown by on every side
PALM = (0.11, 0.04, 0.05)  # m: the palm's length along the closing axis, its width, its height over the tips
CHORD_OPENING = 1.2  # without K and without a measured opening: the opening is this times the chord
JAW_RATIO = 0.5  # without K: jaw / opening unless the method knows better (GG-CNN's and GR-ConvNet's rule)


@dataclass
class PlanarGrasp:
    """A grasp in the image: centre (u, v) px, theta (our convention), opening and jaw px, fingertip depth
    (camera_z, m), quality (the method's score), the metric opening (with a metric camera) and, with a camera
    pose, the world pose of the gripper (graspdata.sim.planar)."""

    u: float
    v: float
    theta: float
    opening: float
    jaw: float
    depth: float
    quality: float
    pose: np.ndarray | None = None
    opening_m: float | None = None
    extra: dict = field(default_factory=dict)

    @property
    def params(self) -> np.ndarray:
        """(5,) rectangle (cx, cy, theta, opening, jaw) for the rectangle metric and predictions files."""
        return np.array([self.u, self.v, self.theta, self.opening, self.jaw], np.float32)


def surface_depth(mask: np.ndarray, depth: np.ndarray) -> float:
    """The depth of the surface around an object: the 90th percentile of a ring of pixels off its mask (made
    within the mask's box grown by the ring, where the whole ring lies)."""
    window = bounds(mask, RING[1])
    m = mask[window].astype(np.uint8)
    values = np.empty(0, depth.dtype)
    if m.size:  # an empty mask has no ring
        outer = cv2.dilate(m, np.ones((2 * RING[1] + 1,) * 2, np.uint8)).astype(bool)
        inner = cv2.dilate(m, np.ones((2 * RING[0] + 1,) * 2, np.uint8)).astype(bool)
        values = depth[window][outer & ~inner]
        values = values[np.isfinite(values)]
    if not values.size:
        values = depth[np.isfinite(depth)]
    return float(np.percentile(values, 90)) if values.size else float("nan")


def surface_of_window(depth: np.ndarray, rect: np.ndarray) -> tuple[float, float]:
    """(highest point under a rectangle, surface around it) for a grasp without an object mask: the 5th
    percentile of the depths inside the rectangle and the 90th of a square window twice its size."""
    cx, cy, _, opening, jaw = (float(v) for v in rect)
    h, w = depth.shape
    half = max(opening, jaw)
    rows = slice(max(0, int(cy - half)), min(h, int(cy + half) + 1))
    cols = slice(max(0, int(cx - half)), min(w, int(cx + half) + 1))
    window = depth[rows, cols]
    window = window[np.isfinite(window)]
    inside = _band_depths(np.ones_like(depth, bool), depth, tuple(rect))
    top = float(np.percentile(inside, 5)) if inside.size else float(np.nanmedian(depth))
    surface = float(np.percentile(window, 90)) if window.size else top
    return top, surface


def _band_depths(mask: np.ndarray, depth: np.ndarray, grasp: tuple[float, ...]) -> np.ndarray:
    """Depths of the object's pixels inside the rectangle (cx, cy, theta, opening, jaw)."""
    cx, cy, theta, opening, jaw = grasp
    rows, cols = pixels(mask)
    d = np.array([np.cos(theta), -np.sin(theta)])
    rel = np.stack([cols - cx, rows - cy], axis=-1)
    along, across = rel @ d, rel @ np.array([-d[1], d[0]])
    inside = (np.abs(along) <= opening / 2 + 0.5) & (np.abs(across) <= jaw / 2 + 0.5)
    values = depth[rows[inside], cols[inside]]
    return values[np.isfinite(values)]


def complete(
    u: float,
    v: float,
    theta: float,
    mask: np.ndarray,
    depth: np.ndarray,
    focal: float | None,
    quality: float = 1.0,
    opening: float | None = None,
    jaw_ratio: float = JAW_RATIO,
) -> PlanarGrasp:
    """The whole grasp at (u, v, theta) on the object `mask`, from the (noisy, NaN-holed) depth image.

    With a focal length the opening follows the labeller's metric rule; without one it is `opening` (px, when
    the method gives one) or CHORD_OPENING times the chord, and the jaw is `jaw_ratio` times it."""
    at = depth[round(v), round(u)]
    rows, cols = pixels(mask)
    seen = depth[rows, cols]
    seen = seen[np.isfinite(seen)]
    near = float(np.percentile(seen, 5)) if seen.size else float(at) if np.isfinite(at) else 0.5
    band = FINGER_WIDTH * focal / near if focal else max(2.0, 0.1 * len(rows) ** 0.5)
    cu, cv, chord = span(mask, u, v, theta, band) if focal else local_span(mask, u, v, theta, band)
    if focal:
        jaw = band
    else:
        measured = opening if opening is not None and np.isfinite(opening) and opening > 0 else None
        opening = measured or chord * CHORD_OPENING
        jaw = opening * jaw_ratio
    depths = _band_depths(mask, depth, (cu, cv, theta, chord, jaw))
    top = float(np.percentile(depths, 5)) if depths.size else near
    surface = surface_depth(mask, depth)
    tcp = min(top + LABELS.grasp_depth, surface - LABELS.table_clearance) if np.isfinite(surface) else top
    if not focal:
        return PlanarGrasp(cu, cv, theta, opening, jaw, tcp, quality)
    opening_m = min(chord * top / focal + LABELS.margin, STROKE)
    return PlanarGrasp(cu, cv, theta, opening_m * focal / top, jaw, tcp, quality, opening_m=opening_m)


def local_span(mask: np.ndarray, u: float, v: float, theta: float, band: float) -> tuple[float, float, float]:
    """Centre and length (px) of the run of object pixels through (u, v) along the closing axis, under a band
    of width `band`: the part the point lies on (a rung of a ladder), not the object's whole extent along the
    line (graspdata.sim.labels.span, the labeller's rule with a metric camera). A point off the mask keeps
    its place."""
    rows, cols = pixels(mask)
    d = np.array([np.cos(theta), -np.sin(theta)])
    rel = np.stack([cols - u, rows - v], axis=-1)
    along, across = rel @ d, rel @ np.array([-d[1], d[0]])
    offsets = np.unique(np.round(along[np.abs(across) <= band / 2 + 0.5]))
    if not len(offsets) or offsets.min() > 1 or offsets.max() < -1:
        return u, v, 1.0
    breaks = np.flatnonzero(np.diff(offsets) > 2)  # a gap of more than one pixel ends a run
    starts, ends = np.r_[offsets[0], offsets[breaks + 1]], np.r_[offsets[breaks], offsets[-1]]
    k = int(np.argmin(np.maximum(starts - 0, 0) + np.maximum(0 - ends, 0)))  # the run holding (or nearest) 0
    lo, hi = float(starts[k]), float(ends[k])
    mid = (lo + hi) / 2
    return u + mid * d[0], v + mid * d[1], hi - lo + 1


def pixels_per_metre(grasp: PlanarGrasp, focal: float | None) -> float:
    """The image's scale at the grasp: focal / depth with a metric camera, else the jaw as a finger's width."""
    return focal / grasp.depth if focal else grasp.jaw / FINGER_WIDTH


def _box(grasp: PlanarGrasp, per_m: float, along: tuple[float, float], across: float) -> np.ndarray:
    """(N, 2) pixel (u, v) grid of the box from along[0] to along[1] m on the closing axis, +-across m off it."""
    a = np.linspace(*along, _samples((along[1] - along[0]) * per_m))[:, None] * per_m
    c = np.linspace(-across, across, _samples(2 * across * per_m))[None, :] * per_m
    d = (np.cos(grasp.theta), -np.sin(grasp.theta))
    n = (-d[1], d[0])
    return np.stack(
        [(grasp.u + a * d[0] + c * n[0]).ravel(), (grasp.v + a * d[1] + c * n[1]).ravel()], axis=-1
    )


def _samples(length_px: float) -> int:
    """Points along a length so that neighbours are at most half a pixel apart."""
    return int(np.ceil(2 * length_px)) + 1


def footprints(grasp: PlanarGrasp, focal: float | None) -> list[tuple[np.ndarray, float]]:
    """(pixel grid, height of its lowest face above the fingertips in m) of each open finger (FINGER_THICKNESS
    outside either end of the opening, the jaw across) and of the palm, each grown by MARGIN, scaled at the
    fingertip depth (or by the jaw without a metric camera: pixels_per_metre)."""
    per_m = pixels_per_metre(grasp, focal)
    half = (grasp.opening_m if grasp.opening_m is not None else grasp.opening / per_m) / 2
    finger = (half - MARGIN, half + FINGER_THICKNESS + MARGIN)
    jaw, palm = FINGER_WIDTH / 2 + MARGIN, (PALM[0] / 2 + MARGIN, PALM[1] / 2 + MARGIN)
    return [
        (_box(grasp, per_m, finger, jaw), 0.0),
        (_box(grasp, per_m, (-finger[1], -finger[0]), jaw), 0.0),
        (_box(grasp, per_m, (-palm[0], palm[0]), palm[1]), PALM[2]),
    ]


def fingers_clear(grasp: PlanarGrasp, depth: np.ndarray, focal: float | None) -> bool:
    """Whether the open gripper can come down to the grasp: for each finger and the palm, at most BLOCKED of
    the seen pixels of its footprint are more than CLEARANCE above its lowest face (a depth-image collision
    check, in the image's scale: pixels_per_metre)."""
    if not (np.isfinite(grasp.depth) and grasp.jaw > 0):
        return True
    h, w = depth.shape
    for points, lift in footprints(grasp, focal):
        cols, rows = np.round(points).astype(int).T
        inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
        values = depth[rows[inside], cols[inside]]
        values = values[np.isfinite(values)]
        if values.size and np.mean(values < grasp.depth - lift - CLEARANCE) > BLOCKED:
            return False
    return True


def clear_first(grasps: list[PlanarGrasp], depth: np.ndarray, focal: float | None) -> list[PlanarGrasp]:
    """The grasps whose fingers are clear (fingers_clear), then the others, each group in its given order."""
    return sorted(grasps, key=lambda g: not fingers_clear(g, depth, focal))
