"""An independent statement of the label maps' pixel rule, for tests: from the parameters, never the corners.

A pixel centre p is inside rectangle (cx, cy, theta, opening, jaw) when its distance outside, the larger of
|(p - c) . d| - opening / 2 and |(p - c) . n| - jaw / 2 (d the closing axis (cos theta, -sin theta), n across
it), is at most the tolerance.
"""

from __future__ import annotations

import numpy as np

from graspdata.geometry import EDGE_TOLERANCE


def distance_outside(params: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W) distance of every pixel centre outside the rectangle (negative inside), in pixels."""
    cx, cy, theta, opening, jaw = np.asarray(params, dtype=np.float64)
    v, u = np.mgrid[0 : size[0], 0 : size[1]].astype(np.float64)
    along = (u - cx) * np.cos(theta) - (v - cy) * np.sin(theta)
    across = (u - cx) * np.sin(theta) + (v - cy) * np.cos(theta)
    return np.maximum(np.abs(along) - opening / 2, np.abs(across) - jaw / 2)


def inside(params: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    return distance_outside(params, size) <= EDGE_TOLERANCE


def random_rects(rng: np.random.Generator, n: int, size: tuple[int, int]) -> np.ndarray:
    """(n, 5) rectangles: any angle, thin jaws (< 1 px) among them, a third at 0, 45 or 90 degrees with
    half-pixel centres and whole sizes (edges through pixel centres: boundary ties), many crossing the
    image border."""
    h, w = size
    params = np.column_stack(
        [
            rng.uniform(-8, w + 8, n),
            rng.uniform(-8, h + 8, n),
            rng.uniform(0, np.pi, n),
            rng.uniform(0.3, 40, n),
            np.where(rng.random(n) < 0.3, rng.uniform(0.05, 1.0, n), rng.uniform(1, 15, n)),
        ]
    )
    tie = np.arange(n) % 3 == 0
    params[tie, :2] = np.round(params[tie, :2] * 2) / 2
    params[tie, 2] = rng.choice([0.0, np.pi / 4, np.pi / 2, float(np.float32(np.pi / 2))], tie.sum())
    params[tie, 3:] = np.round(params[tie, 3:]) + 1
    return params
