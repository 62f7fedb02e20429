"""Y-Net: the grasp angle of an RGB crop as a 180-way classification (the paper's angle network).

Loss: cross-entropy over the bins, against one-hot targets (label_sigma 0, the paper's) or circular Gaussian
soft labels of width label_sigma bins (bins 179 and 0 are neighbours); L2 weight decay through `weight_decay`.
Validation: accuracy exact and within 5, 15 and 30 degrees (modulo 180) of each crop's own label, next to two
baselines on the same crops: a random angle and the closing axis across the short side of the object mask's
minimum-area rectangle.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from train.config import RunConfig
from train.data.items import positive_grasps
from train.data.reader import RGB_MEAN, RGB_STD, Reader
from train.data.ynet import YNetCrops
from train.models.ynet import YNet
from train.tasks.base import Task

BINS = 180
WITHIN = (5, 15, 30)


@dataclass
class YNetConfig(RunConfig):
    fc_width: int = 4096
    label_sigma: float = 0.0
    dropout: float = 0.0
    fc_norm: bool = True
    crop_size: int = 112
    crop_scale: str = "object"
    crop_margin: float = 1.8
    crop_min: float = 32.0
    jitter: float = 0.05
    best_metric: str = "acc_30"

    CHOICES: typing.ClassVar[dict[str, tuple[str, ...]]] = {"crop_scale": ("grasp", "object", "fixed")}
    POSITIVE: typing.ClassVar[tuple[str, ...]] = ("fc_width", "crop_size", "crop_margin")


def soft_targets(labels: torch.Tensor, sigma: float) -> torch.Tensor:
    """(B,) bins -> (B, 180) circular Gaussian distributions (one-hot for sigma 0)."""
    if sigma <= 0:
        return F.one_hot(labels, BINS).float()
    bins = torch.arange(BINS, device=labels.device)
    d = (bins[None, :] - labels[:, None]).remainder(BINS)
    d = torch.minimum(d, BINS - d).float()
    w = torch.exp(-0.5 * (d / sigma) ** 2)
    return w / w.sum(dim=1, keepdim=True)


def bin_error(pred: np.ndarray, label: np.ndarray) -> np.ndarray:
    """Absolute difference of angle bins in degrees, modulo 180."""
    d = np.abs(pred.astype(np.int64) - label.astype(np.int64)) % BINS
    return np.minimum(d, BINS - d)


class YNetTask(Task):
    name = "ynet"
    Config = YNetConfig
    train_metrics = ("loss",)
    val_metrics = (
        "val_loss", "acc_exact", "acc_5", "acc_15", "acc_30",
        "random_15", "random_30", "mask_15", "mask_30",
    )  # fmt: skip
    best = ("acc_30", "max")

    def model(self) -> nn.Module:
        c = self.config
        return YNet(fc_width=c.fc_width, input_size=c.crop_size, dropout=c.dropout, fc_norm=c.fc_norm)

    def datasets(self):
        reader = Reader(self.selection.files)
        train = YNetCrops(reader, positive_grasps(self.selection, "train"), self.config, augment=True)
        val = YNetCrops(reader, positive_grasps(self.selection, "val"), self.config, augment=False)
        return train, val

    def loss(self, model, batch, device):
        logits = model(batch["image"].to(device, non_blocking=True))
        targets = soft_targets(batch["label"].to(device), self.config.label_sigma)
        return F.cross_entropy(logits.float(), targets), {}

    def validate(self, model, batches, device):
        losses, preds, labels, masks = [], [], [], []
        for batch in batches:
            logits = model(batch["image"].to(device)).float()
            label = batch["label"].to(device)
            losses.append(
                F.cross_entropy(logits, soft_targets(label, self.config.label_sigma), reduction="sum")
            )
            preds.append(logits.argmax(1).cpu().numpy())
            labels.append(batch["label"].numpy())
            masks.append(batch["mask_bin"].numpy())
        pred, label, mask = (np.concatenate(v) for v in (preds, labels, masks))
        rng = np.random.default_rng(self.config.seed)
        guess = rng.integers(BINS, size=len(label))
        out = {
            "val_loss": float(torch.stack(losses).sum()) / len(label),
            "acc_exact": float(np.mean(pred == label)),
        }
        err, rnd = bin_error(pred, label), bin_error(guess, label)
        has_mask = mask >= 0
        out.update({f"acc_{d}": float(np.mean(err <= d)) for d in WITHIN})
        out.update({f"random_{d}": float(np.mean(rnd <= d)) for d in (15, 30)})
        mask_err = bin_error(mask[has_mask], label[has_mask])
        out.update(
            {f"mask_{d}": float(np.mean(mask_err <= d)) if has_mask.any() else float("nan") for d in (15, 30)}
        )
        return out

    def conventions(self):
        c = self.config
        return {
            "input": "rgb",
            "crop_size": c.crop_size,
            "crop_scale": c.crop_scale,
            "crop_margin": c.crop_margin,
            "crop_min": c.crop_min,
            "rgb_mean": RGB_MEAN,
            "rgb_std": RGB_STD,
            "bins": BINS,
            "angle": "bin k = k degrees, closing axis counter-clockwise on screen from +u",
        }
