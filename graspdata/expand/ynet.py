"""ynet-1deg: one square crop per grasp, scaled to S x S and rotated every 1 deg over 180 deg (Y-Net data).

The crop is centred on the rectangle and its side is the rectangle's diagonal (times `crop_margin`), so the
rectangle stays inside at any rotation. Each crop sample holds exactly its one rotated rectangle, so its
angle bin is bin(theta + rotation). Crops are cut straight from the source image: one interpolation.
"""

from __future__ import annotations

import math

import numpy as np

from graspdata.expand.base import Base, Output, rotations, tag
from graspdata.expand.options import ExpandOptions
from graspdata.expand.transform import centre_of, rotation
from graspdata.format import GraspFile
from graspdata.render import WARPED_FIELDS
from graspdata.sample import Sample

NAME = "ynet-1deg"
STEP = 1.0
SPAN = 180.0
OPTIONS = ("crop_size", "crop_margin", "positive_only")


def output_size(source_size: tuple[int, int], options: ExpandOptions) -> tuple[int, int]:
    return options.crop_size, options.crop_size


def count(f: GraspFile, n: int, options: ExpandOptions) -> int:
    """How many crops the expansion of the first n source samples writes (at most; degenerate grasps skip)."""
    hi = int(f.h5["grasps/offsets"][n])
    grasps = int(np.count_nonzero(f.h5["grasps/positive"][:hi])) if options.positive_only else hi
    return grasps * len(rotations(options.step or STEP, SPAN))


def crop_side(params: np.ndarray, margin: float = 1.0) -> float:
    """The source-pixel side of the crop of one rectangle (cx, cy, theta, opening, jaw): diagonal x margin."""
    return math.hypot(float(params[3]), float(params[4])) * margin


def crop_matrix(params: np.ndarray, angle_deg: float, crop_size: int, margin: float = 1.0) -> np.ndarray:
    """The (2, 3) source -> crop map of the crop of one rectangle rotated by angle_deg, as the scheme cuts it
    (for `GraspFile.read_warped`: crops cut on the fly at any angle match the expanded file's)."""
    cx, cy = float(params[0]), float(params[1])
    size = (crop_size, crop_size)
    return rotation(angle_deg, (cx, cy), scale=crop_size / crop_side(params, margin), to=centre_of(size))


def base_of(
    sample: Sample, index: int, options: ExpandOptions, size: tuple[int, int]
) -> tuple[Base, list[str]]:
    """The source image itself, with one output per (chosen grasp, rotation)."""
    grasps = sample.grasps
    chosen = np.flatnonzero(grasps.positive) if options.positive_only else np.arange(len(grasps))
    angles = rotations(options.step or STEP, SPAN)
    outputs, warnings = [], []
    for j in chosen.tolist():
        if not crop_side(grasps.params[j], options.crop_margin) > 0:
            warnings.append(f"{sample.id}: grasp {j} has no extent; no crop made")
            continue
        for a in angles:
            m = crop_matrix(grasps.params[j], a, size[0], options.crop_margin)
            extra = {"source_grasp": np.int64(j)}
            outputs.append(Output(f"{sample.id}/g{j:03d}/{tag(a)}", a, m, extra, select=np.array([j])))
    images = {name: getattr(sample, name) for name in WARPED_FIELDS}
    identity = np.eye(2, 3)
    return Base(sample, index, images, identity, grasps, outputs, keep_outside=True), warnings
