"""The height channel every network reads: the height above the support fitted from the image's own depth.

One rule for the detector, Q-Net, the peers and the baselines, in training and at inference
(graspdata.support; docs/geometry.md). The support is fitted once per image on the depth as captured (holes
ignored); heights are then read off the hole-filled depth, for the whole image or for a crop at the crop's
own source coordinates, so a crop of an object reads the same heights as the image around it.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from graspdata.support import NoSupport, Support, fit_support

HEIGHT_SCALE = 0.1  # m: the channel is the height divided by this
FLAT_DEPTH = 1.0  # m: the camera height of `flattened`'s virtual top-down view
HEIGHT_RULE = "support-v1"  # recorded in bundles; bundles made with another rule are refused


def image_support(depth: np.ndarray, K: np.ndarray | None = None, depth_kind: str = "camera_z") -> Support | None:
    """The support of an image's depth (m, NaN = missing), None when too little of it is valid."""
    try:
        return fit_support(depth, K, depth_kind)
    except NoSupport:
        return None


def height_image(support: Support | None, filled: np.ndarray) -> np.ndarray:
    """(H, W) float32 height (m) of every pixel of the hole-filled depth; zeros without a support."""
    if support is None:
        return np.zeros(filled.shape, np.float32)
    if tuple(filled.shape) != support.size:
        support = support.resized(filled.shape)
    return np.nan_to_num(support.height(filled), nan=0.0, posinf=0.0, neginf=0.0)


def flattened(support: Support | None, depth: np.ndarray) -> np.ndarray:
    """The depth a camera looking straight down at the support from FLAT_DEPTH would see: FLAT_DEPTH minus each
    pixel's height (NaN where the depth is missing). Without K, finishing a grasp and checking its fingers
    read this instead of the raw depth, whose ramp (Cornell's range from the robot base rises 0.7 m across the
    board) would otherwise look like an obstacle. The depth itself without a support."""
    if support is None:
        return np.asarray(depth, np.float32)
    if tuple(np.shape(depth)) != support.size:
        support = support.resized(np.shape(depth))
    return (FLAT_DEPTH - support.height(depth)).astype(np.float32)


def crop_height(support: Support | None, crop: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(S, S) float32 height (m) of a hole-filled depth crop that `matrix` (image -> crop) cut from the image."""
    if support is None:
        return np.zeros(crop.shape, np.float32)
    rows, cols = np.indices(crop.shape, dtype=np.float64)
    inverse = cv2.invertAffineTransform(np.asarray(matrix, np.float64))
    h, w = support.size
    # outside the image the crop repeats the edge's depth (BORDER_REPLICATE): read the support at the edge too
    u = np.clip(inverse[0, 0] * cols + inverse[0, 1] * rows + inverse[0, 2], 0, w - 1)
    v = np.clip(inverse[1, 0] * cols + inverse[1, 1] * rows + inverse[1, 2], 0, h - 1)
    return np.nan_to_num(support.height(crop, u, v), nan=0.0, posinf=0.0, neginf=0.0)


def height_tensor(height: np.ndarray, scale: float = HEIGHT_SCALE) -> torch.Tensor:
    """(H, W) height (m) -> (1, H, W) float32 channel, divided by `scale`."""
    return torch.from_numpy(np.ascontiguousarray(height, dtype=np.float32) / np.float32(scale))[None]
