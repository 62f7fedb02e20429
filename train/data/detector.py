"""Detector samples: whole images (RGB, or RGB-D with the height channel) with one target per object instance.

Images are resized to fit inside the `image_size` box, their aspect ratio kept (`fit_size`; a square
Jacquard image is never squashed to 4:3), with the field rules of graspdata.expand.transform (area for
images, exact nearest for masks); instances with fewer than `min_object_pixels` pixels after resizing are
dropped. The height channel is the height above the support fitted to the image's own depth
(train.data.height), computed before any augmentation.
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
from train.data.height import HEIGHT_SCALE, height_image, height_tensor
from train.data.reader import Reader

HEIGHT_CLAMP = (-1.0, 3.0)  # the detector's height channel (height / HEIGHT_SCALE) is clamped to this


def detector_image(rgb: np.ndarray | None, height: np.ndarray | None) -> torch.Tensor:
    """(C, H, W) float input: RGB in [0, 1] if given, then the height channel (from a height map in m) if given."""
    parts = [] if rgb is None else [torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float().div_(255.0)]
    if height is not None:
        parts.append(height_tensor(height, HEIGHT_SCALE).clamp_(*HEIGHT_CLAMP))
    return torch.cat(parts)


def _input(config: Any) -> str:
    """The detector's `input` of a config or of its conventions' dict."""
    return config.get("input", "rgb") if isinstance(config, dict) else config.input


def reads_height(config: Any) -> bool:
    """Whether the detector of this config (or its conventions' dict) reads the height channel."""
    return _input(config) in ("rgbd", "height")


def reads_rgb(config: Any) -> bool:
    """Whether the detector of this config (or its conventions' dict) reads the RGB channels."""
    return _input(config) in ("rgb", "rgbd")


def fit_size(shape: tuple[int, int], box: tuple[int, int] | None) -> tuple[int, int]:
    """(H, W) of an image of `shape` scaled to fit inside `box` (H, W), its aspect ratio kept."""
    h, w = int(shape[0]), int(shape[1])
    if not box:
        return h, w
    scale = min(box[0] / h, box[1] / w)
    return max(1, round(h * scale)), max(1, round(w * scale))


def resized(arrays: dict[str, np.ndarray], box: tuple[int, int] | None) -> dict[str, np.ndarray]:
    """Every field resized to fit inside `box` (aspect kept) with its own filter; unchanged if it fits."""
    size = fit_size(arrays["rgb"].shape[:2], box)
    if arrays["rgb"].shape[:2] == size:
        return arrays
    return {name: shrink(name, a, size) for name, a in arrays.items()}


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
        self.fields = ("rgb", "instance_mask", *(("depth_filled",) if reads_height(config) else ()))

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, key: tuple[int, int]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        k, position = key
        c = self.config
        f, i = (int(v) for v in self.rows[k])
        arrays = resized(self.reader.read(f, i, self.fields), c.image_size or None)
        if "depth_filled" in arrays:
            arrays["height"] = height_image(self.reader.support(f, i), arrays.pop("depth_filled"))
        if self.augment:
            arrays = augmented(arrays, np.random.default_rng([c.seed, position]), c.flips, c.rotate90)
        image = detector_image(arrays["rgb"] if reads_rgb(c) else None, arrays.get("height"))
        return image, instance_targets(np.ascontiguousarray(arrays["instance_mask"]), c.min_object_pixels)
