"""Detector samples: whole images (RGB, or RGB-D with depth as height) with one target per object instance.

Images are resized to `image_size` with the field rules of graspdata.expand.transform (area for images,
exact nearest for masks); instances with fewer than `min_object_pixels` pixels after resizing are dropped.
Training flips left-right and up-down (each with probability 1/2, seeded by the stream position) and, with
`rotate90`, turns the image by a quarter turn with probability 1/2 (a camera looking down sees a scene the
same way at any turn).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset
from torchvision.ops import masks_to_boxes

from graspdata.expand.transform import shrink
from train.data.reader import Reader, height_tensor

DETECTOR_HEIGHT_SCALE = 0.1  # m: the height channel is height above the image's median surface / this


def detector_image(rgb: np.ndarray, depth: np.ndarray | None) -> torch.Tensor:
    """(3 or 4, H, W) float input: RGB in [0, 1], then the height channel when depth is given."""
    x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float().div_(255.0)
    if depth is None:
        return x
    return torch.cat([x, height_tensor(depth, DETECTOR_HEIGHT_SCALE).clamp_(-1.0, 3.0)])


def resized(arrays: dict[str, np.ndarray], size: tuple[int, int] | None) -> dict[str, np.ndarray]:
    """Every field resized to size (H, W) with its own filter; unchanged when size is None or equal."""
    if not size or arrays["rgb"].shape[:2] == tuple(size):
        return arrays
    return {name: shrink(name, a, tuple(size)) for name, a in arrays.items()}


def instance_targets(mask: np.ndarray, min_pixels: int) -> dict[str, torch.Tensor]:
    """boxes (N, 4) xyxy, labels (N,) = 1 and masks (N, H, W) uint8 of the instances of a mask image."""
    ids, counts = np.unique(mask[mask > 0], return_counts=True)
    ids = ids[counts >= min_pixels]
    masks = torch.from_numpy(
        np.stack([mask == k for k in ids]) if len(ids) else np.zeros((0, *mask.shape), bool)
    )
    boxes = masks_to_boxes(masks) if len(ids) else torch.zeros((0, 4))
    boxes[:, 2:] += 1.0  # pixel extents: a one-pixel object is 1 px wide
    return {"boxes": boxes, "labels": torch.ones(len(ids), dtype=torch.int64), "masks": masks.to(torch.uint8)}


def augmented(arrays: dict[str, np.ndarray], rng: np.random.Generator, flips: bool, turn: bool) -> dict:
    """Random flips (left-right, up-down) and a random quarter turn of every field alike."""
    draws = rng.random(3)
    for axis, draw in zip((1, 0), draws[:2], strict=True):
        if flips and draw < 0.5:
            arrays = {name: np.flip(a, axis) for name, a in arrays.items()}
    if turn and draws[2] < 0.5:
        arrays = {name: np.rot90(a) for name, a in arrays.items()}
    return arrays


class DetectorScenes(Dataset):
    """Items are samples (file, sample); `__getitem__` takes (item, stream position) keys."""

    def __init__(self, reader: Reader, rows: np.ndarray, config: Any, augment: bool):
        self.reader, self.rows, self.config, self.augment = reader, rows, config, augment
        self.fields = ("rgb", "instance_mask", *(("depth_filled",) if config.input == "rgbd" else ()))

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, key: tuple[int, int]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        k, position = key
        c = self.config
        f, i = (int(v) for v in self.rows[k])
        arrays = resized(self.reader.read(f, i, self.fields), c.image_size or None)
        if self.augment:
            arrays = augmented(arrays, np.random.default_rng([c.seed, position]), c.flips, c.rotate90)
        image = detector_image(arrays["rgb"], arrays.get("depth_filled"))
        return image, instance_targets(np.ascontiguousarray(arrays["instance_mask"]), c.min_object_pixels)
