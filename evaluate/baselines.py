"""Baselines, scored by the same code as the models.

- Mask baselines: a random grasp on each object's mask, and the mask heuristic (the centroid snapped to the
  mask, closing across the short side of its minimum-area rectangle). They read the TRUE instance mask (a strong
  version of each: no detector errors). Objects are ranked by visible area (largest first) for the heuristic,
  at random for the random baseline.
- The depth heuristic needs no mask: it fits the support to the depth (train.data.height, the networks' own
  rule), takes the components standing more than `min_height` above it, nearest the image centre first, and
  grasps each like the mask heuristic; without K its opening is 1.2 times the rectangle's short side plus 6 px
  and its jaw half of that. It is the floor a learned method must clear on real images.

All of them finish their grasps with evaluate.grasps.complete, like every method.
"""

from __future__ import annotations

import cv2
import numpy as np

from evaluate.grasps import PlanarGrasp, complete
from graspdata.masks import bounds, mask_heuristic_grasp, min_area_rect, pixels
from train.data.height import flattened, height_image, image_support

BASELINES = ("random", "heuristic")
STEPS = (
    0.0,
    -0.15,
    0.15,
    -0.3,
    0.3,
)  # candidate points along the long side, in its length, from the heuristic's
TURNS = (0.0, 20.0, -20.0, 90.0)  # candidate angles about the short side's, degrees
TIE = 1e-3  # px: distances this close to the largest count as equal (most_interior)


def random_grasp(mask: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    """(u, v, theta): a uniformly random pixel of the mask and a uniformly random closing angle."""
    rows, cols = pixels(mask)
    k = int(rng.integers(len(rows)))
    return float(cols[k]), float(rows[k]), float(rng.uniform(0, np.pi))


def heuristic_candidates(mask: np.ndarray) -> list[tuple[float, float, float]]:
    """(u, v, theta) of 24 candidates as the cascade has (6 points x 4 angles), the mask heuristic's first: its
    point, four more along the minimum-area rectangle's long side and the mask's most interior pixel, each with
    the short side's angle, 20 degrees either side of it and the long side's; points snap to the mask."""
    rect = min_area_rect(mask)
    if rect is None:
        return []
    u0, v0, theta = mask_heuristic_grasp(mask, rect)  # not None: the mask has pixels
    length = float(rect[4])
    inner_u, inner_v = most_interior(mask)
    along = np.array([np.sin(theta), np.cos(theta)])  # the long side: perpendicular to the closing axis
    points = [np.array([u0, v0]) + t * length * along for t in STEPS] + [np.array([inner_u, inner_v], float)]
    rows, cols = pixels(mask)
    snapped = [int(np.argmin((cols - u) ** 2 + (rows - v) ** 2)) for u, v in points]
    return [
        (float(cols[k]), float(rows[k]), float((theta + np.deg2rad(turn)) % np.pi))
        for k in snapped
        for turn in TURNS
    ]


def most_interior(mask: np.ndarray) -> tuple[int, int]:
    """(u, v) of the mask pixel farthest from the background (3x3 chamfer distance), the first in raster order
    among those within TIE px of the farthest.

    The distances are taken within the mask's box grown by one pixel: every path from inside it to background
    outside crosses that ring of background first, so they are the whole image's. OpenCV sums them in float,
    and equal sums come out a few ulp apart depending on where the window lies: ties are taken at TIE, so the
    pick is the whole image's too.
    """
    if not mask.any():
        raise ValueError("an empty mask has no interior")
    rows, cols = bounds(mask, margin=1)
    dist = cv2.distanceTransform((mask[rows, cols] != 0).astype(np.uint8), cv2.DIST_L2, 3)
    v, u = np.unravel_index(int(np.argmax(dist >= dist.max() - TIE)), dist.shape)
    return int(u) + cols.start, int(v) + rows.start


class MaskBaseline:
    """A baseline as a predictor over a unified file's arrays (rgb, depth, camera_K, instance_mask)."""

    def __init__(self, kind: str, seed: int = 0, min_pixels: int = 20):
        if kind not in BASELINES:
            raise ValueError(f"baseline must be one of {BASELINES}, not {kind!r}")
        self.name, self.seed, self.min_pixels = kind, seed, min_pixels
        self.options = {"masks": "true", "seed": seed}
        self.calls = 0

    def grasp(self, mask: np.ndarray, depth: np.ndarray, focal: float | None, rng) -> PlanarGrasp | None:
        """This baseline's grasp on one object's mask (None when the mask is too small)."""
        if mask.sum() < self.min_pixels:
            return None
        u, v, theta = random_grasp(mask, rng) if self.name == "random" else mask_heuristic_grasp(mask)
        return complete(u, v, theta, mask, depth, focal, quality=float(mask.sum()))

    def __call__(self, arrays: dict[str, np.ndarray], top: int) -> list[PlanarGrasp]:
        rng = np.random.default_rng([self.seed, self.calls])
        self.calls += 1
        focal = focal_of(arrays.get("camera_K"))
        mask = arrays["instance_mask"]
        depth = arrays["depth"] if focal else flattened(image_support_of(arrays), arrays["depth"])
        grasps = [self.grasp(mask == k, depth, focal, rng) for k in np.unique(mask) if k > 0]
        grasps = [g for g in grasps if g is not None]
        if self.name == "random":
            order = rng.permutation(len(grasps))
            for rank, k in enumerate(order):
                grasps[k].quality = float(len(grasps) - rank)
        return sorted(grasps, key=lambda g: -g.quality)[:top]


def image_support_of(arrays: dict):
    """The support of a sample's captured depth (train.data.height.image_support), None without one."""
    return image_support(arrays["depth"], arrays.get("camera_K"), str(arrays.get("depth_kind", "camera_z")))


def focal_of(K: np.ndarray | None) -> float | None:
    """The mean focal length of a camera matrix, None when it is unknown (NaN)."""
    return float((K[0, 0] + K[1, 1]) / 2) if K is not None and np.isfinite(K).all() else None


class DepthHeuristic:
    """The mask-free depth heuristic as a predictor over a unified file's arrays."""

    name = "depth heuristic"

    def __init__(self, min_height: float = 0.008, min_pixels: int = 50):
        self.min_height, self.min_pixels = min_height, min_pixels
        self.options = {"masks": "none", "min_height": min_height, "min_pixels": min_pixels}

    def components(self, arrays: dict, support=None) -> list[np.ndarray]:
        """The raised components of the image, nearest the image centre first."""
        filled = arrays["depth_filled"]
        support = support if support is not None else image_support_of(arrays)
        raised = (height_image(support, filled) > self.min_height).astype(np.uint8)
        raised = cv2.morphologyEx(raised, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        count, labels, stats, centres = cv2.connectedComponentsWithStats(raised, connectivity=8)
        h, w = filled.shape
        keep = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= self.min_pixels]
        keep.sort(key=lambda k: float(np.hypot(centres[k, 0] - (w - 1) / 2, centres[k, 1] - (h - 1) / 2)))
        return [labels == k for k in keep]

    def __call__(self, arrays: dict, top: int) -> list[PlanarGrasp]:
        focal = focal_of(arrays.get("camera_K"))
        support = image_support_of(arrays)
        depth = arrays["depth"] if focal else flattened(support, arrays["depth"])
        grasps = []
        for rank, mask in enumerate(self.components(arrays, support)[:top]):
            rect = min_area_rect(mask)
            u, v, theta = mask_heuristic_grasp(mask, rect)
            opening = None if focal else 1.2 * float(rect[3]) + 6.0
            grasps.append(complete(u, v, theta, mask, depth, focal, 1.0 / (1 + rank), opening, 0.5))
        return grasps
