"""Rendering a sample through an affine map: the per-field warps, the window a warp reads, moved rectangles.

The lowest layer of the rotation schemes, below the reader and the expansion: `GraspFile.read_warped`
(crops cut on the fly), lazy files (`graspdata.lazyfile`) and `graspdata expand` (materialised outputs) all
render through `render`, so they give the same bytes for the same base and map.

A map is a (2, 3) float64 matrix taking base pixel coordinates to output pixel coordinates (integer
coordinates are pixel centres).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import cv2
import numpy as np

from graspdata.labels import label_maps
from graspdata.sample import Grasps

WARPED_FIELDS = ("rgb", "depth", "depth_filled", "instance_mask")
LABEL_FIELDS = ("quality", "angle", "width")
RENDERED_FIELDS = WARPED_FIELDS + LABEL_FIELDS
FRAME_TOL = 1e-3  # px a corner may lie outside the image and still count as inside
_MARGIN = 3  # px around a footprint: interpolation neighbours stay inside the window

# field -> (interpolation when rotating, interpolation when shrinking, border mode, border value)
# (INTER_NEAREST_EXACT: cv2.resize's INTER_NEAREST is not centred on pixel centres; warpAffine's nearest is)
# depth is resampled nearest so holes stay holes and no depth is invented between an object and the table;
# depth_filled (the networks' input, hole-free) is linear and repeats its edge outside the source.
FIELD_WARPS: dict[str, tuple[int, int, int, float]] = {
    "rgb": (cv2.INTER_LINEAR, cv2.INTER_AREA, cv2.BORDER_CONSTANT, 0.0),
    "depth": (cv2.INTER_NEAREST, cv2.INTER_NEAREST_EXACT, cv2.BORDER_CONSTANT, math.nan),
    "depth_filled": (cv2.INTER_LINEAR, cv2.INTER_AREA, cv2.BORDER_REPLICATE, 0.0),
    "instance_mask": (cv2.INTER_NEAREST, cv2.INTER_NEAREST_EXACT, cv2.BORDER_CONSTANT, 0.0),
}

Window = Callable[[str, slice, slice], np.ndarray]  # (field, rows, cols) -> that window of the base image


def compose(second: np.ndarray, first: np.ndarray) -> np.ndarray:
    """The map that applies `first`, then `second`."""
    out = second[:, :2] @ first
    out[:, 2] += second[:, 2]
    return out


def apply(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (..., 2) points through a (2, 3) affine."""
    points = np.asarray(points, np.float64)
    flat = cv2.transform(points.reshape(-1, 1, 2), matrix)
    return flat.reshape(points.shape)


def footprint(
    matrix: np.ndarray, size: tuple[int, int], base_size: tuple[int, int]
) -> tuple[slice, slice, np.ndarray]:
    """The window (rows, cols) of a base that an output of `size` samples from, and the map from that window.

    Warping the window gives the pixels of warping the whole base up to OpenCV's fixed-point rounding (one
    grey level). Every renderer goes through it, so all of them agree bit for bit.
    """
    corners = cv2.transform(_frame(*size), cv2.invertAffineTransform(matrix))
    us, vs = corners[:, 0, 0].tolist(), corners[:, 0, 1].tolist()  # plain floats: numpy calls cost more
    bh, bw = base_size
    u0 = _clip(math.floor(min(us)) - _MARGIN, 0, bw - 1)
    v0 = _clip(math.floor(min(vs)) - _MARGIN, 0, bh - 1)
    u1 = max(_clip(math.ceil(max(us)) + _MARGIN + 1, 1, bw), u0 + 1)
    v1 = max(_clip(math.ceil(max(vs)) + _MARGIN + 1, 1, bh), v0 + 1)
    shifted = matrix.copy()
    shifted[:, 2] += matrix[:, :2] @ np.array([u0, v0])
    return slice(v0, v1), slice(u0, u1), shifted


@functools.cache
def _frame(h: int, w: int) -> np.ndarray:
    """The corner pixel centres of an (h, w) output, as cv2.transform takes points (not to be changed)."""
    return np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], np.float64).reshape(4, 1, 2)


def _clip(value: int, lo: int, hi: int) -> int:
    return min(max(value, lo), hi)


def warp(name: str, image: np.ndarray, matrix: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resample one image field into an output of `size` (H, W) through `matrix` (source -> output)."""
    interp, _, border, value = FIELD_WARPS[name]
    return cv2.warpAffine(
        image,
        matrix,
        (size[1], size[0]),
        flags=interp,
        borderMode=border,
        borderValue=border_value(image, value),
    )


def border_value(image: np.ndarray, value: float) -> tuple[float, ...]:
    """A field's fill value, once per channel (OpenCV's border value)."""
    return (value,) * (image.shape[2] if image.ndim == 3 else 1)


def move_grasps(grasps: Grasps, matrix: np.ndarray) -> Grasps:
    """The rectangles mapped through `matrix`; parameters and bins are recomputed from the moved corners."""
    corners = apply(matrix, grasps.corners.astype(np.float64))
    return Grasps.from_corners(corners, grasps.positive, grasps.instance, grasps.score)


def inside(grasps: Grasps, size: tuple[int, int]) -> np.ndarray:
    """Which rectangles have all four corners inside an image of `size` (H, W)."""
    c = grasps.corners
    lo, hi = -0.5 - FRAME_TOL, np.array([size[1], size[0]]) - 0.5 + FRAME_TOL
    return ((c >= lo) & (c <= hi)).all(axis=(1, 2))


def carry_grasps(
    grasps: Grasps, matrix: np.ndarray, size: tuple[int, int], keep_outside: bool = False
) -> tuple[Grasps, int]:
    """The rectangles moved into an output of `size`, less those that leave its frame (unless `keep_outside`),
    and how many were dropped."""
    moved = move_grasps(grasps, matrix)
    if keep_outside:
        return moved, 0
    keep = inside(moved, size)
    return moved.select(keep), int(np.count_nonzero(~keep))


def render(
    window: Window,
    fields: Sequence[str],
    matrix: np.ndarray,
    size: tuple[int, int],
    base_size: tuple[int, int],
    rectangles: tuple[np.ndarray, np.ndarray] | None = None,
    quality_mode: str = "full",
) -> dict[str, np.ndarray]:
    """The named fields (of RENDERED_FIELDS) of the output of `size` that `matrix` makes from a base.

    Image fields warp the base window `footprint` names (read through `window`); label maps are drawn from
    `rectangles`, the output's (params, positive) in output pixels, by `graspdata.labels.label_maps` (as
    `Sample.complete` draws them).
    """
    out: dict[str, np.ndarray] = {}
    warped = [name for name in fields if name in WARPED_FIELDS]
    if warped:
        rows, cols, shifted = footprint(matrix, size, base_size)
        for name in warped:
            out[name] = warp(name, window(name, rows, cols), shifted, size)
    if any(name in LABEL_FIELDS for name in fields):
        if rectangles is None:
            raise ValueError("label maps need the output's rectangles")
        maps = label_maps(*rectangles, size, quality_mode)
        out.update({name: m for name, m in zip(LABEL_FIELDS, maps, strict=True) if name in fields})
    return out
