"""Simulation-verified grasp labels: candidate grasps on each object's mask, each executed as a trial.

Candidates: a centre drawn on the object's mask, angles stratified over 180 deg, the centre moved to the
middle of the object's chord along the closing axis, and an opening of that chord plus a margin (capped at
the stroke, so objects wider than the hand yield negatives). Outcome success -> positive rectangle, any
failure -> negative; score = success; jaw = the finger width in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from graspdata.masks import pixels
from graspdata.sim.camera import Camera
from graspdata.sim.gripper import FINGER_WIDTH, STROKE, Gripper
from graspdata.sim.planar import planar_to_pose, pose_to_planar


@dataclass(frozen=True)
class LabelConfig:
    candidates: int = 16  # per object
    margin: float = 0.02  # m added to the object's chord (both sides together)
    grasp_depth: float = 0.02  # m the fingertips reach below the highest point of the chord
    table_clearance: float = 0.004  # m the fingertips stay above the table
    min_pixels: int = 12  # objects with fewer visible pixels get no candidates


@dataclass(frozen=True)
class LabelledGrasp:
    """One executed candidate: rectangle (cx, cy, theta, opening px, jaw px), depth (m) and outcome."""

    params: tuple[float, float, float, float, float]
    depth: float
    opening_m: float
    object: int  # mask id of the target (of the lifted object on success)
    reason: str

    @property
    def success(self) -> bool:
        return self.reason == "success"


def span(mask: np.ndarray, u: float, v: float, theta: float, jaw: float) -> tuple[float, float, float]:
    """Centre (u, v) and length (px) of the object under a finger band of width `jaw` through (u, v).

    The object's pixels within jaw/2 of the closing line through (u, v) are measured along the closing
    axis; the grasp centre moves to the middle of their extent.
    """
    _, _, along, across = _along_across(mask, u, v, theta)
    band = along[np.abs(across) <= jaw / 2 + 0.5]
    lo, hi = (band.min(), band.max()) if len(band) else (0.0, 0.0)
    mid = (lo + hi) / 2
    return u + mid * np.cos(theta), v - mid * np.sin(theta), float(hi - lo + 1)


def _along_across(mask: np.ndarray, u: float, v: float, theta: float) -> tuple[np.ndarray, ...]:
    """Rows, columns and offsets along and across the closing axis through (u, v) of the mask's pixels."""
    rows, cols = pixels(mask)
    d = np.array([np.cos(theta), -np.sin(theta)])
    rel = np.stack([cols - u, rows - v], axis=-1)
    return rows, cols, rel @ d, rel @ np.array([-d[1], d[0]])


def candidates(
    mask: np.ndarray, depth: np.ndarray, camera: Camera, rng: np.random.Generator, config: LabelConfig
) -> list[tuple[np.ndarray, float]]:
    """(world gripper pose, metric opening) candidates for the object covering `mask`."""
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    rows, cols = np.nonzero(inner if inner.sum() >= config.min_pixels else mask)
    surface = float(np.nanmin(depth[mask]))
    jaw = FINGER_WIDTH * camera.focal / surface
    out = []
    n = config.candidates
    for i in range(n):
        theta = (i + rng.random()) / n * np.pi
        k = rng.integers(len(rows))
        cu, cv, length = span(mask, float(cols[k]), float(rows[k]), theta, jaw)
        top = _top_depth(mask, depth, cu, cv, theta, length, jaw)
        table = float(camera.ray_plane_depth(cu, cv))
        tcp = min(top + config.grasp_depth, table - config.table_clearance)
        opening = min(length * top / camera.focal + config.margin, STROKE)
        pose, _ = planar_to_pose(camera, cu, cv, tcp, theta, 1.0)
        out.append((pose, opening))
    return out


def _top_depth(mask, depth, cu, cv, theta, length, jaw) -> float:
    """The smallest depth of the object under the grasp rectangle (its highest point between the fingers)."""
    rows, cols, along, across = _along_across(mask, cu, cv, theta)
    inside = (np.abs(along) <= length / 2 + 0.5) & (np.abs(across) <= jaw / 2 + 0.5)
    values = depth[rows[inside], cols[inside]] if inside.any() else depth[mask]
    return float(np.nanmin(values))


def label_scene(
    gripper: Gripper,
    camera: Camera,
    mask: np.ndarray,
    depth: np.ndarray,
    bodies: dict[int, int],
    rng: np.random.Generator,
    config: LabelConfig | None = None,
) -> list[LabelledGrasp]:
    """Candidates for every object (mask id -> body id in `bodies`), executed; uses clean metric depth."""
    config = config or LabelConfig()
    mask_of = {body: k for k, body in bodies.items()}
    out = []
    for k in sorted(bodies):
        region = mask == k
        if region.sum() < config.min_pixels:
            continue
        for pose, opening in candidates(region, depth, camera, rng, config):
            outcome = gripper.trial(pose, opening)
            u, v, z, theta, opening_px = pose_to_planar(camera, pose, opening)
            jaw = FINGER_WIDTH * camera.focal / z
            target = mask_of.get(outcome.body, k) if outcome.success else k
            out.append(LabelledGrasp((u, v, theta, opening_px, jaw), z, opening, target, outcome.reason))
    return out
