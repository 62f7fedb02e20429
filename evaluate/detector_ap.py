"""Box and mask AP of a cascade bundle's detector on unified files: in all, and per scene kind.

Each image takes the detector's own input path (`train.data.detector.DetectorScenes`, unaugmented: resized to
its image_size, RGB and the height above the fitted support) and is scored as its training validation scores
(`train.tasks.detector`), so the figures are that validation's, on data of the caller's choice: scenes that
chose nothing give the test figure beside the selection figure of the validation that picked the checkpoint.
Simulated sample ids carry their scene kind (`s0-000002-occluded`, `sim/s0-000002-occluded/r005` once
expanded), which separates the occluded scenes, where the detector tends to return a target and the object
lying on it as one; other ids count as "other".

Beside the AP, each kind counts the objects a detection matches (score and mask IoU both `MATCH` or more, one
to one: `matched`), apart for objects whose visible part is one piece and for those another object cuts in two
or more: the case where the detector gives one instance for a target and the object across it (docs/train.md,
"The occluded scenes' masks").
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from evaluate.cascade import first_look, proposal_keys
from evaluate.rectmetric import split_indices
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, mask_method
from graspdata.sim.scenes import KINDS
from train.bundle import Bundle
from train.data.detector import DetectorScenes
from train.data.reader import Reader
from train.tasks.detector import AP_KEYS, ap_metric, ap_values, metric_prediction, metric_truth

FORMAT = "graspkit-detector-ap"
ALL = "all"
MATCH = 0.5  # a detection's score (the cascade's default threshold) and mask IoU for it to match an object
PIECES = ("whole", "split")  # an object's visible part in one piece, or in two or more
OTHER = "other"
_KIND = re.compile(rf"(?:^|/)s\d+-\d+-({'|'.join(KINDS)})(?:/|$)")


def scene_kind(sample_id: str) -> str:
    """The scene kind a simulated sample id names (a capture's scene folder), else "other"."""
    found = _KIND.search(sample_id)
    return found.group(1) if found else OTHER


def _rows(files: list[GraspFile], split: str) -> tuple[np.ndarray, list[str]]:
    """(K, 2) rows (file, sample) of the split part in every file (all samples without one) and their kinds."""
    rows, kinds = [], []
    for k, f in enumerate(files):
        if mask_method(f) == "none":
            raise GraspDataError("detector AP needs instance masks and this file has none", f.path)
        index = split_indices(f, split) if split else np.arange(len(f))
        ids = f.ids
        rows += [(k, int(i)) for i in index]
        kinds += [scene_kind(ids[i]) for i in index]
    return np.array(rows, np.int64).reshape(-1, 2), kinds


def _order(kind: str) -> int:
    return KINDS.index(kind) if kind in KINDS else len(KINDS)


@torch.no_grad()
def _score(net: nn.Module, scenes: DetectorScenes, kinds: list[str], threshold: float, device: str) -> dict:
    """{kind: {images, objects, AP keys}}: "all" first, then the kinds in KINDS' order; AP None without objects
    (COCO's AP is undefined there; pycocotools says -1)."""
    groups = [ALL, *sorted(set(kinds), key=_order)]
    metrics = {g: ap_metric() for g in groups}
    counts = {g: [0, 0] for g in groups}
    found = {g: {p: [0, 0] for p in PIECES} for g in groups}
    for k, kind in enumerate(kinds):
        image, target = scenes[(k, 0)]
        pred, truth = metric_prediction(net([image.to(device)])[0], threshold), metric_truth(target)
        hits = matched(pred, truth, scenes.config.min_object_pixels)
        for g in (ALL, kind):
            metrics[g].update([pred], [truth])
            counts[g][0] += 1
            counts[g][1] += len(target["boxes"])
            for piece, hit in hits:
                found[g][piece][0] += hit
                found[g][piece][1] += 1
    out = {}
    for g in groups:
        aps = ap_values(metrics[g]) if counts[g][1] else dict.fromkeys(AP_KEYS)
        out[g] = {"images": counts[g][0], "objects": counts[g][1], **aps, "matched": found[g]}
    return out


def matched(
    pred: dict[str, torch.Tensor], truth: dict[str, torch.Tensor], min_piece: int = 1
) -> list[tuple[str, bool]]:
    """Per true object: whether its visible part is whole or split (PIECES: two or more 8-connected pieces of
    `min_piece` pixels or more), and whether a detection scoring MATCH or more matched it. Detections are matched
    one to one in score order, each to the unmatched object it covers best at mask IoU MATCH or more, as COCO
    matches them: one detection over a target and the object across it matches one of the two at most."""
    objects = truth["masks"].flatten(1).float()
    order = torch.argsort(pred["scores"], descending=True, stable=True)
    kept = pred["masks"][order][pred["scores"][order] >= MATCH].flatten(1).float()
    inter = kept @ objects.T
    iou = inter / (kept.sum(1, keepdim=True) + objects.sum(1) - inter).clamp(min=1)
    hit = torch.zeros(len(objects), dtype=torch.bool)
    for row in iou:
        free = torch.where(hit, -1.0, row)
        if len(free) and free.max() >= MATCH:
            hit[int(free.argmax())] = True
    return [(PIECES[_pieces(m, min_piece) > 1], bool(h)) for m, h in zip(truth["masks"], hit, strict=True)]


def _pieces(mask: torch.Tensor, min_pixels: int) -> int:
    """The 8-connected pieces of `mask` with at least `min_pixels` pixels."""
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask.numpy().astype(np.uint8), connectivity=8)
    return int((stats[1:count, cv2.CC_STAT_AREA] >= min_pixels).sum())


def detector_ap(
    model: str | Path, data: list[Path], split: str = "", device: str = "cpu", proposals: int = 0
) -> dict[str, Any]:
    """{format, model, data, split, proposals, first_look, kinds: {kind: {images, objects, box_ap50, box_ap, mask_ap50,
    mask_ap, matched: {whole, split: [matched, objects]} (`matched`)}}}; `proposals` as the cascade's option (0:
    the bundle's own; the cascade's second look is not scored: AP ranks every detection of every image, and a
    look taken only where the first keeps none has no place in that ranking)."""
    bundle = Bundle(model)
    config = bundle.config("detector")
    # as the cascade runs it
    net = bundle.model("detector", device, channels_last=True, inference=proposal_keys(proposals))
    files = [GraspFile(p) for p in data]
    try:
        rows, kinds = _rows(files, split)
        if not len(rows):
            raise GraspDataError(f"no samples to score{f' in split {split}' if split else ''}", data[0])
        scenes = DetectorScenes(Reader(files), rows, config, augment=False)
        scored = _score(net, scenes, kinds, config.mask_threshold, device)
    finally:
        for f in files:
            f.close()
    return {
        "format": FORMAT,
        "model": str(model),
        "data": [str(p) for p in data],
        "split": split,
        "proposals": proposals,
        "first_look": first_look(config, proposals),  # the proposals kept before and after NMS
        "kinds": scored,
    }
