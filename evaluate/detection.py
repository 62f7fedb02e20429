"""Box and mask AP of a cascade bundle's detector on unified files: in all, and per scene kind.

Each image takes the detector's own input path (`train.data.detector.DetectorScenes`, unaugmented: resized to
its image_size, RGB and the height above the fitted support), so the figures are what its training validation
computes, on data of the caller's choice: an untouched test fold gives the test figure beside the selection
figure of the validation that picked the checkpoint. Simulated sample ids end in their scene kind
(`s0-000002-occluded`), which separates the occluded scenes, where the detector tends to return a target and
the object lying on it as one; other ids count as "other".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchmetrics.detection import MeanAveragePrecision

from evaluate.rectmetric import split_indices
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, mask_method
from graspdata.sim.scenes import KINDS
from train.bundle import Bundle
from train.data.detector import DetectorScenes
from train.data.reader import Reader
from train.tasks.detector import AP_KEYS

FORMAT = "graspkit-detection-ap"
ALL = "all"


def scene_kind(sample_id: str) -> str:
    """The scene kind a simulated sample id ends in, else "other"."""
    tail = sample_id.rsplit("-", 1)[-1]
    return tail if tail in KINDS else "other"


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


def _prediction(output: dict[str, torch.Tensor], threshold: float) -> dict[str, torch.Tensor]:
    return {
        "boxes": output["boxes"].float().cpu(),
        "scores": output["scores"].float().cpu(),
        "labels": output["labels"].cpu(),
        "masks": (output["masks"][:, 0] > threshold).cpu(),
    }


def _scores(metric: MeanAveragePrecision) -> dict[str, float]:
    result = metric.compute()
    return {name: float(result[key]) for name, key in AP_KEYS.items()}


@torch.no_grad()
def detection_ap(model: str | Path, data: list[Path], split: str = "", device: str = "cpu") -> dict[str, Any]:
    """{format, model, data, split, kinds: {kind: {images, objects, box_ap50, box_ap, mask_ap50, mask_ap}}}
    with "all" first, then the scene kinds in KINDS' order, then "other"."""
    bundle = Bundle(model)
    config = bundle.config("detector")
    net = bundle.model("detector", device)
    files = [GraspFile(p) for p in data]
    try:
        rows, kinds = _rows(files, split)
        if not len(rows):
            raise GraspDataError(f"no samples to score{f' in split {split}' if split else ''}", data[0])
        scenes = DetectorScenes(Reader(files), rows, config, augment=False)
        metrics = {name: MeanAveragePrecision(iou_type=("bbox", "segm"), backend="pycocotools")
                   for name in (ALL, *sorted(set(kinds), key=_order))}  # fmt: skip
        counts = {name: [0, 0] for name in metrics}
        for k, kind in enumerate(kinds):
            image, target = scenes[(k, 0)]
            pred = _prediction(net([image.to(device)])[0], config.mask_threshold)
            truth = {"boxes": target["boxes"], "labels": target["labels"], "masks": target["masks"].bool()}
            for name in (ALL, kind):
                metrics[name].update([pred], [truth])
                counts[name][0] += 1
                counts[name][1] += len(target["boxes"])
    finally:
        for f in files:
            f.close()
    out = {n: {"images": counts[n][0], "objects": counts[n][1], **_scores(m)} for n, m in metrics.items()}
    return {
        "format": FORMAT,
        "model": str(model),
        "data": [str(p) for p in data],
        "split": split,
        "kinds": out,
    }


def _order(kind: str) -> int:
    return KINDS.index(kind) if kind in KINDS else len(KINDS)
