"""Q-Net: per-pixel grasp quality of an object's depth crop (the paper's quality network).

Loss: smooth L1 between the sigmoid output and the quality label. Validation: the loss and the rate at which
the best pixel on the object's mask falls on a positive label, next to two same-run baselines on the same
crops: the crop centre (the rectangle centre) and a random pixel of the mask.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from train.config import ConfigError, RunConfig
from train.data.items import objects_with_grasps
from train.data.qnet import QNetCrops
from train.data.reader import HEIGHT_SCALE, Reader
from train.models.qnet import QNet
from train.tasks.base import Task


@dataclass
class QNetConfig(RunConfig):
    crop_size: int = 96
    crop_margin: float = 1.5
    crop_min: float = 48.0
    inputs: str = "depth"
    rotate: bool = True
    jitter: float = 0.1
    best_metric: str = "hit_rate"

    CHOICES: typing.ClassVar[dict[str, tuple[str, ...]]] = {"inputs": ("depth", "depth+mask")}
    POSITIVE: typing.ClassVar[tuple[str, ...]] = ("crop_size", "crop_margin")

    def check(self) -> None:
        super().check()
        if self.crop_size % 4:
            raise ConfigError(f"crop_size: {self.crop_size} is not a multiple of 4 (Q-Net halves it twice)")


def best_on_mask(pred: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B,) flat index of the highest prediction on each mask (the whole crop where a mask is empty)."""
    scores = pred.flatten(1).float()
    m = mask.flatten(1)
    m = torch.where(m.any(1, keepdim=True), m, torch.ones_like(m))
    return scores.masked_fill(~m, float("-inf")).argmax(1)


class QNetTask(Task):
    name = "qnet"
    Config = QNetConfig
    val_metrics = ("val_loss", "hit_rate", "centre_rate", "random_rate")
    best = ("hit_rate", "max")

    def model(self) -> nn.Module:
        return QNet(in_channels=2 if self.config.inputs == "depth+mask" else 1)

    def datasets(self):
        reader = Reader(self.selection.files)
        train = QNetCrops(reader, objects_with_grasps(self.selection, "train"), self.config, augment=True)
        val = QNetCrops(reader, objects_with_grasps(self.selection, "val"), self.config, augment=False)
        return train, val

    def loss(self, model, batch, device):
        pred = model(batch["input"].to(device, non_blocking=True))
        return F.smooth_l1_loss(pred.float(), batch["quality"].to(device)), {}

    def validate(self, model, batches, device):
        rng = np.random.default_rng(self.config.seed)
        total, n, hits = 0.0, 0, {"hit_rate": 0, "centre_rate": 0, "random_rate": 0}
        for batch in batches:
            pred = model(batch["input"].to(device)).float().cpu()
            quality, mask = batch["quality"], batch["mask"]
            total += float(F.smooth_l1_loss(pred, quality, reduction="sum")) / quality[0].numel()
            flat = quality.flatten(1)
            hits["hit_rate"] += int(flat.gather(1, best_on_mask(pred, mask)[:, None]).sum())
            size = quality.shape[-1]
            hits["centre_rate"] += int(flat[:, (size // 2) * size + size // 2].sum())
            for q, m in zip(flat, mask.flatten(1), strict=True):
                on = torch.nonzero(m).flatten() if m.any() else torch.arange(len(m))
                hits["random_rate"] += int(q[on[rng.integers(len(on))]])
            n += len(quality)
        return {"val_loss": total / n, **{k: v / n for k, v in hits.items()}}

    def conventions(self):
        c = self.config
        return {
            "input": c.inputs,
            "crop_size": c.crop_size,
            "crop_margin": c.crop_margin,
            "crop_min": c.crop_min,
            "height": f"median depth of the crop minus depth, divided by {HEIGHT_SCALE} m",
            "depth": "depth_filled",
        }
