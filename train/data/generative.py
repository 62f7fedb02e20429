"""Samples for the generative peers (GG-CNN2, GR-ConvNet): image crops with quality, angle and width targets.

Training crops are NOT centred on a ground-truth grasp (GG-CNN and GR-ConvNet centre their Cornell crops on the
label, which tells the network where the grasp is): a window of crop_size * s pixels (s uniform in
[zoom_min, 1], as the peers' zoom) at a uniformly random place in the image, rotated by a random angle about its
centre and resized to crop_size. Validation reads whole images. Targets come from graspdata's label maps
(train.models.decode.encode_maps): quality, cos 2theta, sin 2theta and width / width_scale.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from graspdata.expand.transform import rotation
from train.data.height import height_image, height_tensor
from train.data.reader import Reader, rgb_tensor
from train.models.decode import encode_maps

LABELS = ("quality", "angle", "width")


def generative_input(rgb: np.ndarray | None, height: np.ndarray | None) -> torch.Tensor:
    """(C, H, W): the height channel of a height map in m (depth inputs), normalised RGB, or both (RGB-D: RGB
    first)."""
    parts = []
    if rgb is not None:
        parts.append(rgb_tensor(rgb))
    if height is not None:
        parts.append(height_tensor(height))
    return torch.cat(parts)


def input_fields(kind: str) -> tuple[str, ...]:
    return {"depth": ("depth_filled",), "rgb": ("rgb",), "rgbd": ("rgb", "depth_filled")}[kind]


def window_matrix(size: tuple[int, int], crop: int, rng: np.random.Generator, config: Any) -> np.ndarray:
    """A random source -> crop map: window side crop*s, centre anywhere it fits, random rotation."""
    h, w = size
    side = crop * rng.uniform(config.zoom_min, 1.0)
    half = side / 2
    cx = rng.uniform(half - 0.5, w - half - 0.5) if w > side else (w - 1) / 2
    cy = rng.uniform(half - 0.5, h - half - 0.5) if h > side else (h - 1) / 2
    angle = rng.uniform(0, 360) if config.rotate else 0.0
    return rotation(angle, (cx, cy), scale=crop / side, to=((crop - 1) / 2, (crop - 1) / 2))


class GenerativeCrops(Dataset):
    """Items are samples (file, sample); `__getitem__` takes (item, stream position) keys."""

    def __init__(self, reader: Reader, rows: np.ndarray, config: Any, augment: bool):
        self.reader, self.rows, self.config, self.augment = reader, rows, config, augment
        self.fields = input_fields(config.input)

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, key: tuple[int, int]) -> dict[str, Any]:
        k, position = key
        c = self.config
        f, i = (int(v) for v in self.rows[k])
        if self.augment:
            size = self.reader.files[f].image_size
            matrix = window_matrix(size, c.crop_size, np.random.default_rng([c.seed, position]), c)
            out = self.reader.warped(f, i, (*self.fields, *LABELS), matrix, (c.crop_size, c.crop_size))
            height = self.reader.height_crop(f, i, out["depth_filled"], matrix) if "depth_filled" in out else None
        else:
            out = self.reader.read(f, i, (*self.fields, *LABELS))
            filled = out.get("depth_filled")
            height = None if filled is None else height_image(self.reader.support(f, i), filled)
        targets = encode_maps(out["quality"], out["angle"], out["width"], c.width_scale)
        x = generative_input(out.get("rgb"), height)
        item = {"input": x, "targets": torch.from_numpy(np.stack(targets).astype(np.float32))}
        if not self.augment:
            item["index"] = torch.tensor(k)
        return item
