"""Mask baselines, scored by the same code as the models: a random grasp on each object's mask, and the mask
heuristic (the centroid snapped to the mask, closing across the short side of its minimum-area rectangle).

They read the TRUE instance mask (a strong version of each: no detector errors) and finish their grasps with
evaluate.grasps.complete, like every method. Objects are ranked by visible area (largest first) for the
heuristic, at random for the random baseline.
"""

from __future__ import annotations

import numpy as np

from evaluate.grasps import PlanarGrasp, complete
from graspdata.masks import mask_heuristic_grasp

BASELINES = ("random", "heuristic")


def random_grasp(mask: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    """(u, v, theta): a uniformly random pixel of the mask and a uniformly random closing angle."""
    rows, cols = np.nonzero(mask)
    k = int(rng.integers(len(rows)))
    return float(cols[k]), float(rows[k]), float(rng.uniform(0, np.pi))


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
        K = arrays.get("camera_K")
        focal = float((K[0, 0] + K[1, 1]) / 2) if K is not None and np.isfinite(K).all() else None
        mask = arrays["instance_mask"]
        grasps = [self.grasp(mask == k, arrays["depth"], focal, rng) for k in np.unique(mask) if k > 0]
        grasps = [g for g in grasps if g is not None]
        if self.name == "random":
            order = rng.permutation(len(grasps))
            for rank, k in enumerate(order):
                grasps[k].quality = float(len(grasps) - rank)
        return sorted(grasps, key=lambda g: -g.quality)[:top]
