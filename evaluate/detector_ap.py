"""Box and mask AP of a cascade bundle's detector on unified files: in all, and per scene kind.

Each image takes the detector's own input path (`train.data.detector.DetectorScenes`, unaugmented: resized to
its image_size, RGB and the height above the fitted support) and is scored as its training validation scores
(`train.tasks.detector`), so the figures are that validation's, on data of the caller's choice: scenes that
chose nothing give the test figure beside the selection figure of the validation that picked the checkpoint.
Simulated sample ids carry their scene kind (`s0-000002-occluded`, `sim/s0-000002-occluded/r005` once
expanded), which separates the occluded scenes, where the detector tends to return a target and the object
lying on it as one; other ids count as "other".
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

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
    for k, kind in enumerate(kinds):
        image, target = scenes[(k, 0)]
        pred, truth = metric_prediction(net([image.to(device)])[0], threshold), metric_truth(target)
        for g in (ALL, kind):
            metrics[g].update([pred], [truth])
            counts[g][0] += 1
            counts[g][1] += len(target["boxes"])
    out = {}
    for g in groups:
        aps = ap_values(metrics[g]) if counts[g][1] else dict.fromkeys(AP_KEYS)
        out[g] = {"images": counts[g][0], "objects": counts[g][1], **aps}
    return out


def detector_ap(
    model: str | Path, data: list[Path], split: str = "", device: str = "cpu", proposals: int = 0
) -> dict[str, Any]:
    """{format, model, data, split, proposals, first_look, kinds: {kind: {images, objects, box_ap50, box_ap, mask_ap50,
    mask_ap}}}; `proposals` as the cascade's option (0: the bundle's own; the cascade's second look is not
    scored: AP ranks every detection of every image, and a look taken only where the first keeps none has no
    place in that ranking)."""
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
