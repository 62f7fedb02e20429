"""Y-Net samples: RGB crops of positive grasp rectangles, rotated on the fly, labelled with their angle bin.

A crop is centred on the rectangle (jittered in training) and rotated by a whole number of degrees a, so its
label is bin(theta + a), exactly as `graspdata expand --scheme ynet-1deg` labels its crops. Training draws a new
rotation per draw; validation gives every crop one fixed rotation (seeded by the item), so all 180 bins occur.
The side of the crop follows `crop_scale` (docs/train.md): the grasp rectangle's diagonal ("grasp", the
expansion's rule), the short side of the object's minimum-area rectangle ("object": about a grasp's opening,
and what the cascade can reproduce at inference, where the grasp is not known yet) or a fixed number of
pixels ("fixed"); times crop_margin, at least crop_min.

A file made by `graspdata expand --scheme ynet-1deg` (lazy or materialised) already holds every rotation: its
samples are read as they are (resized to crop_size if needed), each labelled with the bin of its one grasp.
"""

from __future__ import annotations

import json
import math
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from graspdata.format import GraspFile
from graspdata.geometry import angle_bin
from graspdata.masks import min_area_rect
from train.data.reader import Reader, crop_matrix, rgb_tensor

VAL_STREAM = 1 << 40  # validation rotations come from default_rng([seed, VAL_STREAM + item])


def crop_side(scale: str, margin: float, minimum: float, grasp: np.ndarray, rect: np.ndarray | None) -> float:
    """The side (px) of a Y-Net crop around a grasp rectangle; `rect` is its object's rectangle (or None)."""
    if scale == "fixed":
        return float(minimum)
    object_scale = scale == "object" and rect is not None
    side = min(rect[3], rect[4]) if object_scale else math.hypot(grasp[3], grasp[4])
    return max(float(side) * margin, float(minimum))


class YNetCrops(Dataset):
    """Items are positive grasps (file, sample, grasp); `__getitem__` takes (item, stream position) keys."""

    def __init__(self, reader: Reader, rows: np.ndarray, config: Any, augment: bool):
        self.reader, self.rows, self.config, self.augment = reader, rows, config, augment
        self.expanded = [is_ynet_expansion(f) for f in reader.files]

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, key: tuple[int, int]) -> dict[str, Any]:
        k, position = key
        c = self.config
        f, i, j = (int(v) for v in self.rows[k])
        if self.expanded[f]:
            return self._stored(f, i, j)
        stream = position if self.augment else VAL_STREAM + k
        rng = np.random.default_rng([c.seed, stream])
        grasp = self.reader.grasps(f, i).params[j].astype(np.float64)
        instance = int(self.reader.grasps(f, i).instance[j])
        rect = (
            self.reader.object_rect(f, i, instance) if c.crop_scale == "object" or not self.augment else None
        )
        angle = float(rng.integers(180))
        side = crop_side(c.crop_scale, c.crop_margin, c.crop_min, grasp, rect)
        shift = rng.uniform(-c.jitter, c.jitter, 2) * side if self.augment else np.zeros(2)
        matrix = crop_matrix(grasp[0] + shift[0], grasp[1] + shift[1], side, c.crop_size, angle)
        rgb = self.reader.warped(f, i, ("rgb",), matrix, (c.crop_size, c.crop_size))["rgb"]
        label = int(angle_bin(grasp[2] + math.radians(angle)))
        mask_bin = -1 if rect is None else int(angle_bin(rect[2] + math.radians(angle)))
        return {"image": rgb_tensor(rgb), "label": torch.tensor(label), "mask_bin": torch.tensor(mask_bin)}

    def _stored(self, f: int, i: int, j: int) -> dict[str, Any]:
        """A crop of a ynet-1deg expansion, as stored (its rotation is already in its label)."""
        size = self.config.crop_size
        arrays = self.reader.read(f, i, ("rgb", "instance_mask"))
        rgb, mask = arrays["rgb"], arrays["instance_mask"]
        if rgb.shape[:2] != (size, size):
            rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
        grasps = self.reader.grasps(f, i)
        rect = min_area_rect(mask == grasps.instance[j]) if grasps.instance[j] >= 1 else None
        return {
            "image": rgb_tensor(rgb),
            "label": torch.tensor(int(grasps.angle_bin[j])),
            "mask_bin": torch.tensor(-1 if rect is None else int(angle_bin(rect[2]))),
        }


def is_ynet_expansion(f: GraspFile) -> bool:
    """Whether the file was made by `graspdata expand --scheme ynet-1deg`."""
    return json.loads(f.attrs.get("expansion", "{}") or "{}").get("scheme") == "ynet-1deg"
