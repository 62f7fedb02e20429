"""Y-Net's angle error per label bin, on crops of the positive grasps of the scored samples.

The crops follow the training rule (train.data.ynet.crop_side, train.data.reader.crop_matrix and rgb_tensor,
with the bundle's Y-Net conventions), centred on each grasp and rotated by ROTATIONS, so every 10-degree group
of labels holds every grasp once. Next to Y-Net: the angle of the object mask's minimum-area rectangle (the
baseline of Y-Net's own validation) and a uniformly random guess, whose expected error is exactly 45 degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from evaluate.report import plot
from graspdata.format import GraspFile
from graspdata.geometry import angle_bin
from graspdata.masks import min_area_rect
from graspdata.render import warp
from train.bundle import Bundle
from train.data.reader import crop_matrix, rgb_tensor
from train.data.ynet import crop_side
from train.tasks.ynet import bin_error

ROTATIONS = tuple(range(0, 180, 10))  # degrees each crop is turned by
GROUP = 10  # degrees of label per bar
RANDOM_ERROR = 45.0  # mean |error| of a uniform guess over 180 one-degree bins, modulo 180
BATCH = 64


@dataclass
class BinErrors:
    ynet: np.ndarray  # (180 // GROUP,) mean |error| (deg) per label group
    mask: np.ndarray  # the same for the mask rectangle's angle (NaN where no mask)
    errors: np.ndarray  # (crops,) Y-Net's errors
    mask_errors: np.ndarray  # (crops with a mask,) the mask rectangle's errors
    grasps: int


def positive_grasps(data: GraspFile, indices: np.ndarray, limit: int) -> list[tuple[int, int]]:
    """(sample, grasp) of the positives of `indices` in sample-id order, `limit` of them evenly spaced."""
    ids = data.ids
    items = [
        (int(i), int(j))
        for i in sorted(indices.tolist(), key=lambda k: ids[k])
        for j in np.flatnonzero(data.grasps(int(i)).positive)
    ]
    if len(items) <= limit:
        return items
    return [items[k] for k in np.linspace(0, len(items) - 1, limit).round().astype(int)]


def _crops(data: GraspFile, items: list[tuple[int, int]], conv: dict, progress: bool):
    """(crop tensor, label bin, mask rectangle's bin or -1) per item and rotation."""
    size = conv["crop_size"]
    for i, j in tqdm(items, desc="Y-Net bins", unit="grasp", disable=not progress):
        arrays = data.read(i, ("rgb", "instance_mask"))
        grasps = data.grasps(i)
        grasp, instance = grasps.params[j].astype(np.float64), int(grasps.instance[j])
        mask = arrays["instance_mask"] == instance if instance >= 1 else None
        rect = min_area_rect(mask) if mask is not None and mask.any() else None
        side = crop_side(conv["crop_scale"], conv["crop_margin"], conv["crop_min"], grasp, rect)
        for angle in ROTATIONS:
            matrix = crop_matrix(grasp[0], grasp[1], side, size, angle)
            label = int(angle_bin(grasp[2] + math.radians(angle)))
            mask_bin = -1 if rect is None else int(angle_bin(rect[2] + math.radians(angle)))
            yield rgb_tensor(warp("rgb", arrays["rgb"], matrix, (size, size))), label, mask_bin


@torch.no_grad()
def measure(
    bundle: Bundle,
    data: GraspFile,
    indices: np.ndarray,
    limit: int,
    device: str = "cpu",
    progress: bool = True,
) -> BinErrors | None:
    """Y-Net's errors per label group on up to `limit` positive grasps of `indices`; None without any."""
    items = positive_grasps(data, indices, limit)
    if not items:
        return None
    net, conv = bundle.model("ynet", device), bundle.conventions("ynet")
    preds, labels, masks, batch = [], [], [], []
    for crop, label, mask_bin in _crops(data, items, conv, progress):
        batch.append(crop)
        labels.append(label)
        masks.append(mask_bin)
        if len(batch) == BATCH:
            preds.append(net(torch.stack(batch).to(device)).float().argmax(1).cpu().numpy())
            batch = []
    if batch:
        preds.append(net(torch.stack(batch).to(device)).float().argmax(1).cpu().numpy())
    pred, label, mask = np.concatenate(preds), np.asarray(labels), np.asarray(masks)
    return per_group(bin_error(pred, label), label, mask, len(items))


def per_group(errors: np.ndarray, label: np.ndarray, mask: np.ndarray, grasps: int) -> BinErrors:
    group = label // GROUP
    has = mask >= 0
    mask_errors = bin_error(mask[has], label[has])
    n = 180 // GROUP
    ynet = np.array([errors[group == g].mean() if (group == g).any() else np.nan for g in range(n)])
    masked = group[has]
    by_mask = np.array([mask_errors[masked == g].mean() if (masked == g).any() else np.nan for g in range(n)])
    return BinErrors(ynet, by_mask, errors, mask_errors, grasps)


def figure(result: BinErrors):
    """Bars of Y-Net's mean error per label group, the mask rectangle's as a line, random as a level."""
    fig, ((ax,),) = plot.new(7, 2.6)
    starts = np.arange(0, 180, GROUP)
    ax.bar(starts + GROUP / 2, result.ynet, width=GROUP * 0.85, color="C0", label="Y-Net")
    if np.isfinite(result.mask).any():
        ax.plot(starts + GROUP / 2, result.mask, "s--", color="C2", ms=3, label="mask rectangle's angle")
    ax.axhline(RANDOM_ERROR, color="grey", ls=":", label="random guess (expected 45)")
    ax.set(
        xlabel="label angle (deg), groups of 10 bins",
        ylabel="mean |error| (deg, mod 180)",
        xlim=(0, 180),
        ylim=(0, 92),
        xticks=range(0, 181, 30),
    )
    ax.set_title(
        f"Y-Net angle error per label bin ({len(result.errors)} crops of {result.grasps} grasps)", fontsize=9
    )
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3, axis="y")
    return fig
