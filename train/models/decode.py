"""Generative grasp maps <-> grasp rectangles: the one decoding every generative network shares.

decode_maps follows GG-CNN and GR-ConvNet: Gaussian smoothing (sigma 2 on quality and on the angle, sigma
1 on width), peaks by `skimage.feature.peak_local_max(q, min_distance=20, threshold_abs=0.2)` (which, as
there, skips peaks within min_distance of the border), theta = atan2(sin 2theta, cos 2theta) / 2, jaw =
opening / 2. The angle is smoothed as its cos 2theta and sin 2theta maps, not as the angle image they
smooth: the same Gaussian in angle space, without their error where the angle wraps (89 and -89 deg average
to 0 there). The width is decoded as encode_maps normalised it: opening = width * width_scale, the width
clipped to the targets' [0, 1] first (an undertrained width head can go negative; theirs pass that on).
"""

from __future__ import annotations

import numpy as np
from skimage.feature import peak_local_max
from skimage.filters import gaussian

from graspdata.geometry import bin_to_angle, normalize_angle
from graspdata.labels import NO_ANGLE


def encode_maps(
    quality_map: np.ndarray, angle_bin_map: np.ndarray, width_map: np.ndarray, width_scale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Training targets (quality, cos 2theta, sin 2theta, width / width_scale clipped to [0, 1]), float32,
    from a unified file's /samples/quality, /samples/angle (bins, 255 = none) and /samples/width (px) maps."""
    has_angle = angle_bin_map != NO_ANGLE
    two_theta = 2 * bin_to_angle(angle_bin_map)
    cos2 = np.where(has_angle, np.cos(two_theta), 0.0)
    sin2 = np.where(has_angle, np.sin(two_theta), 0.0)
    width = np.clip(np.asarray(width_map, dtype=np.float64) / width_scale, 0.0, 1.0)
    return tuple(np.asarray(m, dtype=np.float32) for m in (quality_map, cos2, sin2, width))


def decode_maps(
    quality: np.ndarray,
    cos2: np.ndarray,
    sin2: np.ndarray,
    width: np.ndarray,
    *,
    width_scale: float,
    num_peaks: int = 1,
    min_distance: int = 20,
    threshold: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Up to num_peaks rectangles (K, 5) float32 (cx, cy, theta, opening, jaw) and their (K,) scores (the
    smoothed quality), best first, from (H, W) maps: the peaks above `threshold` (-inf: the best peaks)."""
    q, c, s = (gaussian(np.asarray(m, dtype=np.float64), 2.0) for m in (quality, cos2, sin2))
    w = gaussian(np.asarray(width, dtype=np.float64), 1.0)
    peaks = peak_local_max(q, min_distance=min_distance, threshold_abs=threshold, num_peaks=num_peaks)
    rows, cols = peaks[np.argsort(-q[tuple(peaks.T)], kind="stable")].T
    theta = normalize_angle(0.5 * np.arctan2(s[rows, cols], c[rows, cols]))
    opening = np.clip(w[rows, cols], 0.0, 1.0) * width_scale
    rects = np.stack([cols, rows, theta, opening, opening / 2], axis=-1).astype(np.float32)
    return rects.reshape(-1, 5), q[rows, cols].astype(np.float32)
