"""The peers, trained by the same harness on the same data: GG-CNN2- and GR-ConvNet-style generative nets.

Loss: the sum over the four maps (quality, cos 2theta, sin 2theta, width) of MSE (GG-CNN's) or smooth L1
(GR-ConvNet's). Validation: that loss and the rectangle-metric accuracy of the top-1 decoded grasp of each whole
validation image (exact polygon IoU > 0.25 and angle within 30 deg of a positive rectangle).
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.data import default_collate

from graspdata.geometry import rect_match
from train.config import RunConfig
from train.data.generative import GenerativeCrops
from train.data.height import HEIGHT_RULE, HEIGHT_SCALE
from train.data.items import samples_of
from train.data.reader import RGB_MEAN, RGB_STD, Reader
from train.models.decode import decode_maps
from train.models.ggcnn2 import GGCNN2
from train.models.grconvnet import GRConvNet
from train.tasks.base import Task

CHANNELS = {"depth": 1, "rgb": 3, "rgbd": 4}
TERMS = ("loss_quality", "loss_cos2", "loss_sin2", "loss_width")  # one loss term per map
# A quality_input_std below this at the end of training: the network's quality map no longer depends on its input
COLLAPSED = 0.001


@dataclass
class GenerativeConfig(RunConfig):
    input: str = "depth"
    crop_size: int = 224
    zoom_min: float = 0.5
    rotate: bool = True
    width_scale: float = 150.0
    loss: str = "mse"
    batch_size: int = 8
    best_metric: str = "rect_acc"
    min_distance: int = 20
    peak_threshold: float = 0.2

    CHOICES: typing.ClassVar[dict[str, tuple[str, ...]]] = {
        "input": tuple(CHANNELS),
        "loss": ("mse", "smooth_l1"),
    }
    POSITIVE: typing.ClassVar[tuple[str, ...]] = ("crop_size", "width_scale")


@dataclass
class GRConvNetConfig(GenerativeConfig):
    input: str = "rgbd"
    loss: str = "smooth_l1"
    channel_size: int = 32
    dropout: float = 0.0


def quality_input_std(quality: torch.Tensor) -> float:
    """How much a batch's predicted quality changes with the input: its standard deviation across the batch at
    each pixel, averaged over the pixels (quality units; 0 for one map whatever the input, as from a dead layer;
    NaN for a batch of one)."""
    q = quality.detach().float()
    return float(q.std(dim=0, correction=0).mean()) if len(q) > 1 else math.nan


def positives(data: GenerativeCrops, k: int) -> np.ndarray:
    """The positive ground-truth rectangles of item k of a dataset."""
    f, i = (int(v) for v in data.rows[k])
    g = data.reader.files[f].grasps(i)
    return g.params[g.positive]


def _each(batches: typing.Iterable) -> typing.Iterator[dict]:
    """The batches of a loader whose collate may split a batch into a list of one-item batches."""
    for group in batches:
        yield from group if isinstance(group, list) else [group]


class GenerativeTask(Task):
    train_metrics = ("loss", *TERMS, "quality_input_std")
    val_metrics = ("val_loss", "rect_acc")
    best = ("rect_acc", "max")

    def datasets(self):
        reader = Reader(self.selection.files)
        train = GenerativeCrops(reader, samples_of(self.selection, "train"), self.config, augment=True)
        val = GenerativeCrops(reader, samples_of(self.selection, "val"), self.config, augment=False)
        return train, val

    def collate(self, batch: list[dict]) -> dict | list[dict]:
        """One batch, or one batch per item where validation images differ in size (files of several sizes)."""
        if len({tuple(item["input"].shape) for item in batch}) == 1:
            return default_collate(batch)
        return [default_collate([item]) for item in batch]

    def _terms(self, maps, targets: torch.Tensor) -> list[torch.Tensor]:
        fn = F.mse_loss if self.config.loss == "mse" else F.smooth_l1_loss
        return [fn(m.float(), targets[:, k : k + 1]) for k, m in enumerate(maps)]

    def loss(self, model, batch, device):
        targets = batch["targets"].to(device, non_blocking=True)
        maps = model(batch["input"].to(device, non_blocking=True))
        terms = self._terms(maps, targets)
        values = {n: float(t.detach()) for n, t in zip(TERMS, terms, strict=True)}
        return sum(terms), {**values, "quality_input_std": quality_input_std(maps.quality)}

    def warning(self, means: dict[str, float]) -> str | None:
        spread = means.get("quality_input_std", math.nan)
        if not spread < COLLAPSED:  # NaN (batches of one) says nothing
            return None
        return (
            f"its quality map barely depends on its input (quality_input_std {spread:.5f} over the last logged "
            "steps): a collapsed network, whose grasps mean nothing (docs/train.md, 'A collapsed peer')"
        )

    def validate(self, model, batches, device):
        total, n, hits, scored = 0.0, 0, 0, 0
        data = batches.dataset
        for batch in _each(batches):
            maps = model(batch["input"].to(device))
            total += float(sum(self._terms(maps, batch["targets"].to(device)))) * len(batch["input"])
            n += len(batch["input"])
            arrays = [m.float().cpu().numpy()[:, 0] for m in maps]
            for b, k in enumerate(batch["index"].tolist()):
                truth = positives(data, k)
                if not len(truth):
                    continue
                scored += 1
                params, _ = self._decode(*(a[b] for a in arrays))
                hits += bool(len(params)) and rect_match(params[0], truth)
        return {"val_loss": total / n, "rect_acc": hits / scored if scored else float("nan")}

    def _decode(self, q, cos2, sin2, width):
        c = self.config
        return decode_maps(
            q,
            cos2,
            sin2,
            width,
            width_scale=c.width_scale,
            min_distance=c.min_distance,
            threshold=c.peak_threshold,
        )

    def conventions(self):
        c = self.config
        return {
            "input": c.input,
            "rgb_mean": RGB_MEAN,
            "rgb_std": RGB_STD,
            "height": f"height above the support fitted to the depth (graspdata.support), divided by "
            f"{HEIGHT_SCALE} m",
            "height_rule": HEIGHT_RULE,
            "width_scale": c.width_scale,
            "crop_size": c.crop_size,
            "min_distance": c.min_distance,
            "peak_threshold": c.peak_threshold,
        }


class GGCNN2Task(GenerativeTask):
    name = "ggcnn2"
    Config = GenerativeConfig

    def model(self) -> nn.Module:
        return GGCNN2(in_channels=CHANNELS[self.config.input])


class GRConvNetTask(GenerativeTask):
    name = "grconvnet"
    Config = GRConvNetConfig

    def model(self) -> nn.Module:
        c = self.config
        return GRConvNet(in_channels=CHANNELS[c.input], channel_size=c.channel_size, dropout=c.dropout)
