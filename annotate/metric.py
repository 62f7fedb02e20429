"""What a rectangle means for the gripper: metric opening, finger width and depth, via the file's camera."""

from __future__ import annotations

import numpy as np

from graspdata.sim.camera import Camera
from graspdata.sim.planar import planar_to_pose


class MetricView:
    """Turns pixel rectangles of one sample into gripper terms (graspdata.sim.planar); None without a camera."""

    def __init__(self, K: np.ndarray, pose: np.ndarray, depth_filled: np.ndarray):
        self.camera = None
        if np.isfinite(K).all():
            pose = pose if np.isfinite(pose).all() else np.eye(4)
            h, w = depth_filled.shape
            self.camera = Camera(np.asarray(K, np.float64), np.asarray(pose, np.float64), w, h)
        self.depth = depth_filled

    def describe(self, params: np.ndarray) -> str | None:
        """'opening 42 mm, fingers 12 mm wide, at 0.653 m' for (cx, cy, theta, opening, jaw), or None."""
        if self.camera is None:
            return None
        cx, cy, theta, opening, jaw = (float(x) for x in params)
        h, w = self.depth.shape
        z = float(self.depth[int(np.clip(round(cy), 0, h - 1)), int(np.clip(round(cx), 0, w - 1))])
        if not np.isfinite(z) or z <= 0:
            return None
        _, opening_m = planar_to_pose(self.camera, cx, cy, z, theta, opening)
        _, jaw_m = planar_to_pose(self.camera, cx, cy, z, theta + np.pi / 2, jaw)
        return f"opening {opening_m * 1e3:.0f} mm, fingers {jaw_m * 1e3:.0f} mm wide, at {z:.3f} m"
