"""Planar grasp (u, v, depth, theta, opening px) <-> 6-DoF gripper pose and metric opening, via the camera.

The gripper frame (graspdata/sim/assets/gripper_2f85.urdf) has its origin between the fingertips, +z the
approach direction and +x the closing axis. A planar grasp approaches along the camera's optical axis; its
`depth` is the camera_z of the fingertips; theta follows the dataset convention (closing axis, counter-clockwise
on screen from +u, i.e. toward -v); the opening in pixels is measured in the image plane at `depth`.
"""

from __future__ import annotations

import numpy as np

from graspdata.geometry import normalize_angle
from graspdata.sim.camera import Camera


def planar_to_pose(
    camera: Camera, u: float, v: float, depth: float, theta: float, opening_px: float
) -> tuple[np.ndarray, float]:
    """(world-from-gripper 4x4 pose, metric opening) of a planar grasp seen by `camera`."""
    fx, fy = camera.K[0, 0], camera.K[1, 1]
    per_px = np.array([np.cos(theta) / fx, -np.sin(theta) / fy])  # metres per pixel at unit depth
    scale = float(np.linalg.norm(per_px))
    rot_cam = camera.pose[:3, :3]
    x = rot_cam @ np.array([*(per_px / scale), 0.0])
    z = rot_cam[:, 2]
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    pose[:3, 3] = camera.backproject(u, v, depth)
    return pose, float(opening_px * depth * scale)


def pose_to_planar(
    camera: Camera, pose: np.ndarray, opening_m: float
) -> tuple[float, float, float, float, float]:
    """(u, v, depth, theta, opening px) of a gripper pose; its closing axis is projected onto the image."""
    u, v, depth = camera.project(pose[:3, 3])
    axis = camera.pose[:3, :3].T @ pose[:3, 0]
    planar = axis[:2] / np.linalg.norm(axis[:2])
    px = planar * np.array([camera.K[0, 0], camera.K[1, 1]])
    theta = float(normalize_angle(np.arctan2(-px[1], px[0])))
    return float(u), float(v), float(depth), theta, float(opening_m * np.linalg.norm(px) / depth)
