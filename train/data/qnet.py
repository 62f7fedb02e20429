"""Q-Net samples: height crops of objects with the quality label (and the opening label) over the same crop.

An item is one object (an instance with at least one positive grasp). Its crop is the square around the
centre of the object's minimum-area rectangle, `crop_margin` times the rectangle's long side (at least
`crop_min` px), resized to crop_size; training rotates it by a random angle and jitters the centre. The input is
the height above the support fitted to the whole image (train.data.height; metres / HEIGHT_SCALE), with the
object's mask as a second channel when `inputs` is depth+mask. With `opening_head`, the target also holds the
opening of the grasp covering each pixel as a fraction of the crop's side (0 where no grasp covers it), so
the opening scales with the object like the crop; `opening_ref` "object" instead takes it as a fraction of
OBJECT_UNIT times the object's rectangle's short side, so it follows the object's width and not its length
(opening_unit). The cascade cuts the same crop around a detected object's rectangle at inference and reads the
opening the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from train.data.height import height_tensor
from train.data.reader import Reader, crop_matrix

VAL_STREAM = 1 << 40
FIELDS = ("depth_filled", "instance_mask", "quality", "width")


def object_crop_side(rect: np.ndarray, margin: float, minimum: float) -> float:
    """The side (px) of the square crop around an object's minimum-area rectangle."""
    return max(float(max(rect[3], rect[4])) * margin, float(minimum))


# The channel is a sigmoid, so its unit must exceed nearly every label: on 90 objects of the demo's training
# scenes the grasps open 1.32 short sides at the median, 3.76 at the 99th percentile and 4.06 at most (small
# objects: the chord plus the 2 cm margin); the few above the unit saturate.
OBJECT_UNIT = 4.0
OPENING_REFS = {"crop": "crop side", "object": f"{OBJECT_UNIT:g} x the object rectangle's short side"}


def opening_unit(rect: np.ndarray, ref: str, margin: float, minimum: float) -> float:
    """The image pixels that one unit of Q-Net's opening channel stands for (OPENING_REFS)."""
    if ref == "object":
        return max(OBJECT_UNIT * float(min(rect[3], rect[4])), 1.0)
    return object_crop_side(rect, margin, minimum)


def qnet_input(height: np.ndarray, mask: np.ndarray | None) -> torch.Tensor:
    """(C, S, S): the height channel of a crop's heights (m), and the object mask when given."""
    channel = height_tensor(height)
    if mask is None:
        return channel
    return torch.cat([channel, torch.from_numpy(mask.astype(np.float32))[None]])


class QNetCrops(Dataset):
    """Items are objects (file, sample, instance); `__getitem__` takes (item, stream position) keys."""

    def __init__(self, reader: Reader, rows: np.ndarray, config: Any, augment: bool):
        self.reader, self.rows, self.config, self.augment = reader, rows, config, augment

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, key: tuple[int, int]) -> dict[str, Any]:
        k, position = key
        c = self.config
        f, i, instance = (int(v) for v in self.rows[k])
        rng = np.random.default_rng([c.seed, position if self.augment else VAL_STREAM + k])
        rect = self.reader.object_rect(f, i, instance)
        side = object_crop_side(rect, c.crop_margin, c.crop_min)
        angle = float(rng.uniform(0, 360)) if self.augment and c.rotate else 0.0
        shift = rng.uniform(-c.jitter, c.jitter, 2) * side if self.augment else np.zeros(2)
        matrix = crop_matrix(rect[0] + shift[0], rect[1] + shift[1], side, c.crop_size, angle)
        out = self.reader.warped(f, i, FIELDS, matrix, (c.crop_size, c.crop_size))
        mask = out["instance_mask"] == instance
        height = self.reader.height_crop(f, i, out["depth_filled"], matrix)
        x = qnet_input(height, mask if c.inputs == "depth+mask" else None)
        unit = c.crop_size * (opening_unit(rect, c.opening_ref, c.crop_margin, c.crop_min) / side)  # crop px
        return {
            "input": x,
            "quality": torch.from_numpy(out["quality"].astype(np.float32))[None],
            "opening": torch.from_numpy(out["width"].astype(np.float32) / unit)[None],
            "mask": torch.from_numpy(mask),
        }
