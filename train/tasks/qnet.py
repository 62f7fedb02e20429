"""Q-Net: per-pixel grasp quality of an object's height crop (the paper's quality network), and its opening.

Loss: smooth L1 between the sigmoid output and the quality label; with `opening_head` (ours, not the
paper's), plus `opening_weight` times the smooth L1 of the opening channel against the opening label (a
fraction of the unit `opening_ref` names: train.data.qnet.OPENING_REFS) on the pixels a positive grasp
covers. Validation: the loss and the rate at which the best pixel on the object's mask falls on a positive
label, next to two same-run baselines on the same crops: the crop centre (the rectangle centre) and a random
pixel of the mask; with the opening head, the median relative error of the opening at that pixel, next to a
constant opening (the median of the validation crops' own openings, a baseline that has seen the answers).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from train.config import ConfigError, RunConfig
from train.data.height import HEIGHT_RULE, HEIGHT_SCALE
from train.data.items import objects_with_grasps
from train.data.qnet import OPENING_REFS, QNetCrops
from train.data.reader import Reader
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
    opening_head: bool = True
    opening_weight: float = 1.0
    opening_ref: str = "crop"
    best_metric: str = "hit_rate"

    CHOICES: typing.ClassVar[dict[str, tuple[str, ...]]] = {
        "inputs": ("depth", "depth+mask"),
        "opening_ref": tuple(OPENING_REFS),
    }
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
    train_metrics = ("loss", "loss_quality", "loss_opening")
    val_metrics = ("val_loss", "hit_rate", "centre_rate", "random_rate", "opening_error", "constant_error")
    best = ("hit_rate", "max")

    def model(self) -> nn.Module:
        c = self.config
        return QNet(in_channels=2 if c.inputs == "depth+mask" else 1, outputs=2 if c.opening_head else 1)

    def datasets(self):
        reader = Reader(self.selection.files)
        train = QNetCrops(reader, objects_with_grasps(self.selection, "train"), self.config, augment=True)
        val = QNetCrops(reader, objects_with_grasps(self.selection, "val"), self.config, augment=False)
        return train, val

    def _terms(
        self, pred: torch.Tensor, batch: dict, device: torch.device
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(quality loss, opening loss: 0 without the head or where no grasp covers a pixel)."""
        quality = F.smooth_l1_loss(pred[:, :1].float(), batch["quality"].to(device))
        if not self.config.opening_head:
            return quality, torch.zeros((), device=device)
        target = batch["opening"].to(device)
        covered = target > 0
        if not covered.any():
            return quality, torch.zeros((), device=device)
        return quality, F.smooth_l1_loss(pred[:, 1:2].float()[covered], target[covered])

    def loss(self, model, batch, device):
        quality, opening = self._terms(model(batch["input"].to(device, non_blocking=True)), batch, device)
        total = quality + self.config.opening_weight * opening
        return total, {"loss_quality": float(quality.detach()), "loss_opening": float(opening.detach())}

    def validate(self, model, batches, device):
        rng = np.random.default_rng(self.config.seed)
        total, n, hits = 0.0, 0, {"hit_rate": 0, "centre_rate": 0, "random_rate": 0}
        opened: list[tuple[float, float]] = []  # (predicted, true) opening at the best pixel on a positive
        for batch in batches:
            out = model(batch["input"].to(device)).float().cpu()
            pred, quality, mask = out[:, :1], batch["quality"], batch["mask"]
            total += float(F.smooth_l1_loss(pred, quality, reduction="sum")) / quality[0].numel()
            flat = quality.flatten(1)
            best = best_on_mask(pred, mask)[:, None]
            hits["hit_rate"] += int(flat.gather(1, best).sum())
            if self.config.opening_head:
                opened += _openings(
                    out[:, 1].flatten(1).gather(1, best), batch["opening"].flatten(1).gather(1, best)
                )
            size = quality.shape[-1]
            hits["centre_rate"] += int(flat[:, (size // 2) * size + size // 2].sum())
            for q, m in zip(flat, mask.flatten(1), strict=True):
                on = torch.nonzero(m).flatten() if m.any() else torch.arange(len(m))
                hits["random_rate"] += int(q[on[rng.integers(len(on))]])
            n += len(quality)
        return {"val_loss": total / n, **{k: v / n for k, v in hits.items()}, **_opening_errors(opened)}

    def conventions(self):
        c = self.config
        return {
            "input": c.inputs,
            "crop_size": c.crop_size,
            "crop_margin": c.crop_margin,
            "crop_min": c.crop_min,
            "height": f"height above the support fitted to the whole image (graspdata.support), divided by "
            f"{HEIGHT_SCALE} m",
            "height_rule": HEIGHT_RULE,
            "depth": "depth_filled",
            "outputs": ["quality", f"opening / {OPENING_REFS[c.opening_ref]}"]
            if c.opening_head
            else ["quality"],
            "opening_ref": c.opening_ref,
            "jaw_ratio": jaw_ratio(self.selection) if self.selection is not None else JAW_RATIO,
        }


JAW_RATIO = 0.5  # jaw / opening where no training grasps say otherwise (the peers' rule)


def jaw_ratio(selection) -> float:
    """The median jaw / opening of the positive grasps of the training part (the cascade's jaw without K), over
    the split's own files: extra_data (thousands of simulated grasps beside a few real images) is left out."""
    own = len(selection.files) - selection.extra
    ratios = []
    for f, samples in zip(selection.files[:own], selection.parts["train"][:own], strict=True):
        offsets, positive = f.h5["grasps/offsets"][:], f.h5["grasps/positive"][:]
        rows = np.concatenate([np.arange(offsets[i], offsets[i + 1]) for i in samples] or [np.zeros(0, int)])
        rows = rows[positive[rows]]
        params = f.h5["grasps/params"][np.sort(rows)] if len(rows) else np.zeros((0, 5), np.float32)
        ratios.append(params[:, 4] / np.maximum(params[:, 3], 1e-6))
    values = np.concatenate(ratios) if ratios else np.zeros(0)
    return round(float(np.median(values)), 3) if len(values) else JAW_RATIO


def _openings(pred: torch.Tensor, true: torch.Tensor) -> list[tuple[float, float]]:
    """(predicted, true) openings of the items whose best pixel a grasp covers."""
    return [(float(p), float(t)) for p, t in zip(pred.flatten(), true.flatten(), strict=True) if t > 0]


def _opening_errors(opened: list[tuple[float, float]]) -> dict[str, float]:
    """Median relative opening error of the head and of the constant (median true) opening."""
    if not opened:
        return {"opening_error": float("nan"), "constant_error": float("nan")}
    pred, true = np.array(opened).T
    constant = np.median(true)
    return {
        "opening_error": float(np.median(np.abs(pred - true) / true)),
        "constant_error": float(np.median(np.abs(constant - true) / true)),
    }
