"""The affine maps both rotation schemes share: building them, cropping and shrinking bases, moving cameras.

A map is a (2, 3) float64 matrix taking source pixel coordinates to output pixel coordinates (integer
coordinates are pixel centres). `rotation(angle)` turns image content counter-clockwise on screen, so a
rectangle with theta becomes theta + angle (our theta is counter-clockwise on screen, toward -v).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from graspdata.render import FIELD_WARPS, apply, border_value


def centre_of(size: tuple[int, int]) -> tuple[float, float]:
    """The (u, v) centre of an image of size (H, W), in pixel-centre coordinates."""
    return (size[1] - 1) / 2.0, (size[0] - 1) / 2.0


def rotation(
    angle_deg: float,
    centre: tuple[float, float],
    *,
    scale: float = 1.0,
    to: tuple[float, float] | None = None,
) -> np.ndarray:
    """Rotate by angle_deg (counter-clockwise on screen) and scale about `centre`, which lands on `to`."""
    m = cv2.getRotationMatrix2D((float(centre[0]), float(centre[1])), float(angle_deg), float(scale))
    if to is not None:
        m[:, 2] += (to[0] - centre[0], to[1] - centre[1])
    return m


def scaling(sx: float, sy: float, offset: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Resample by (sx, sy) after shifting by -offset, keeping pixel centres consistent (as cv2.resize)."""
    return np.array(
        [[sx, 0.0, (0.5 - offset[0]) * sx - 0.5], [0.0, sy, (0.5 - offset[1]) * sy - 0.5]], np.float64
    )


def shrink(name: str, image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize one image field to `size` (H, W) with the field's down-sampling filter."""
    return cv2.resize(image, (size[1], size[0]), interpolation=FIELD_WARPS[name][1])


def pad_crop(name: str, image: np.ndarray, origin: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """The window of `size` (H, W) whose top-left pixel is `origin` (u, v), padded by the field's border."""
    h, w = image.shape[:2]
    u0, v0 = origin
    top, left = max(0, -v0), max(0, -u0)
    bottom, right = max(0, v0 + size[0] - h), max(0, u0 + size[1] - w)
    inner = image[max(v0, 0) : min(v0 + size[0], h), max(u0, 0) : min(u0 + size[1], w)]
    if not (top or left or bottom or right):
        return inner.copy()
    _, _, border, value = FIELD_WARPS[name]
    if inner.size == 0:
        return np.full((*size, *image.shape[2:]), value, image.dtype)
    return cv2.copyMakeBorder(inner, top, bottom, left, right, border, value=border_value(image, value))


def move_camera(
    K: np.ndarray | None, pose: np.ndarray | None, matrix: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Intrinsics and camera-to-world pose of the image resampled through `matrix` (NaN where unknown).

    Any affine with a positive determinant is an upper-triangular intrinsic times an in-plane roll of the
    camera (RQ decomposition), so both stay exact: depth along the optical axis is unchanged.
    """
    nan_k, nan_pose = np.full((3, 3), np.nan, np.float32), np.full((4, 4), np.nan, np.float32)
    if K is None or not np.isfinite(K).all():
        return nan_k, nan_pose
    b = matrix[:, :2] @ np.asarray(K, np.float64)[:2, :2]
    r = math.hypot(b[1, 0], b[1, 1])
    if r == 0 or np.linalg.det(b) <= 0:
        return nan_k, nan_pose
    cos, sin = b[1, 1] / r, -b[1, 0] / r
    roll = np.array([[cos, sin, 0.0], [-sin, cos, 0.0], [0.0, 0.0, 1.0]])
    k = np.eye(3)
    k[0, 0] = (b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]) / r
    k[0, 1] = (b[0, 0] * b[1, 0] + b[0, 1] * b[1, 1]) / r
    k[1, 1] = r
    k[:2, 2] = apply(matrix, np.asarray(K, np.float64)[:2, 2])
    if pose is None or not np.isfinite(pose).all():
        return k.astype(np.float32), nan_pose
    unroll = np.eye(4)
    unroll[:3, :3] = roll.T
    return k.astype(np.float32), (np.asarray(pose, np.float64) @ unroll).astype(np.float32)
