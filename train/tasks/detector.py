"""The detector: torchvision's Mask R-CNN with two classes (background, graspable object).

Validation: box and mask AP@0.5 and AP@[.5:.95] by torchmetrics' MeanAveragePrecision (pycocotools backend).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field

import torch
from torch import nn

from graspdata.errors import GraspDataError
from graspdata.format import mask_method
from train.config import ConfigError, RunConfig
from train.data.detector import HEIGHT_CLAMP, DetectorScenes, reads_rgb
from train.data.height import HEIGHT_RULE, HEIGHT_SCALE
from train.data.items import samples_of
from train.data.reader import Reader
from train.models.backbones import check_width
from train.models.detector import MASK_HEADS, build_detector
from train.models.errors import ModelConfigError
from train.tasks.base import Task

if typing.TYPE_CHECKING:
    from torchmetrics.detection import MeanAveragePrecision

LOSSES = (
    "loss_classifier",
    "loss_box_reg",
    "loss_mask",
    "loss_occluder",
    "loss_objectness",
    "loss_rpn_box_reg",
)
INPUT_CHANNELS = {"rgb": 3, "rgbd": 4, "height": 1}  # "height": the height above the support alone
AP_KEYS = {"box_ap50": "bbox_map_50", "box_ap": "bbox_map", "mask_ap50": "segm_map_50", "mask_ap": "segm_map"}


@dataclass
class DetectorConfig(RunConfig):
    backbone: str = "resnet50_fpn"
    backbone_width: int = 0
    input: str = "rgb"
    image_size: list[int] = field(default_factory=list)
    norm: str = "batch"
    trainable_layers: int | None = None
    returned_layers: list[int] = field(default_factory=list)
    fpn_channels: int = 256
    anchor_sizes: list[list[int]] = field(default_factory=list)
    rpn_pre_nms_top_n_train: int = 2000
    rpn_post_nms_top_n_train: int = 2000
    rpn_pre_nms_top_n_test: int = 1000
    rpn_post_nms_top_n_test: int = 1000
    box_batch_size_per_image: int = 512
    box_detections_per_img: int = 100
    mask_head_channels: int = 256
    mask_head: str = "standard"
    box_head_width: int = 1024
    roi_sampling_ratio: int = 2
    weights: str = ""
    flips: bool = True
    rotate90: bool = False
    train_scales: list[float] = field(default_factory=list)
    min_object_pixels: int = 20
    mask_threshold: float = 0.5
    batch_size: int = 2
    best_metric: str = "box_ap50"

    EVAL_ONLY: typing.ClassVar[tuple[str, ...]] = ("rpn_pre_nms_top_n_test", "rpn_post_nms_top_n_test")
    CHOICES: typing.ClassVar[dict[str, tuple[str, ...]]] = {
        "input": tuple(INPUT_CHANNELS),
        "norm": ("batch", "group"),
        "mask_head": MASK_HEADS,
        "backbone": ("resnet50_fpn", "resnet18_fpn", "resnet34_fpn", "mobilenet_v3_fpn"),
    }

    def check(self) -> None:
        super().check()
        try:
            check_width(self.backbone, self.backbone_width)
        except ModelConfigError as exc:
            raise ConfigError(exc.message) from None


def input_sizes(box: list[int], scales: list[float]) -> tuple[tuple[int, ...], int]:
    """torchvision's (min_size, max_size) for images fitted to `box`: at each training step the short side is
    drawn from box x scales (multi-scale training); evaluation uses the box itself (the last min_size)."""
    if not box:
        return (800,), 1333
    short, long = min(box), max(box)
    sizes = tuple(round(short * s) for s in scales if s != 1.0)
    return (*sizes, short), round(long * max([1.0, *scales]))


def to_device(images, targets, device):
    images = [im.to(device, non_blocking=True) for im in images]
    targets = [{k: v.to(device, non_blocking=True) for k, v in t.items()} for t in targets]
    return images, targets


def metric_prediction(output: dict[str, torch.Tensor], mask_threshold: float) -> dict[str, torch.Tensor]:
    """One image's eval-mode Mask R-CNN output as MeanAveragePrecision takes it (masks binarised)."""
    return {
        "boxes": output["boxes"].float().cpu(),
        "scores": output["scores"].float().cpu(),
        "labels": output["labels"].cpu(),
        "masks": (output["masks"][:, 0] > mask_threshold).cpu(),
    }


def metric_truth(target: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """One image's instance targets as MeanAveragePrecision takes them."""
    return {"boxes": target["boxes"], "labels": target["labels"], "masks": target["masks"].bool()}


def ap_metric() -> MeanAveragePrecision:
    """COCO box and mask AP, pycocotools' (what validation and `grasp-eval detector-ap` compute). Imported here:
    torchmetrics takes as long to import as torchvision, and most commands never compute AP."""
    from torchmetrics.detection import MeanAveragePrecision

    return MeanAveragePrecision(iou_type=("bbox", "segm"), backend="pycocotools")


def ap_values(metric: MeanAveragePrecision) -> dict[str, float]:
    """The AP_KEYS of a metric's result."""
    result = metric.compute()
    return {name: float(result[key]) for name, key in AP_KEYS.items()}


class DetectorTask(Task):
    name = "detector"
    Config = DetectorConfig
    train_metrics = ("loss", *LOSSES)
    val_metrics = tuple(AP_KEYS)
    best = ("box_ap50", "max")

    def model(self) -> nn.Module:
        c = self.config
        min_size, max_size = input_sizes(c.image_size, c.train_scales)
        return build_detector(
            c.backbone,
            backbone_width=c.backbone_width,
            in_channels=INPUT_CHANNELS[c.input],
            norm=c.norm,
            trainable_layers=c.trainable_layers,
            returned_layers=tuple(c.returned_layers) or None,
            fpn_channels=c.fpn_channels,
            anchor_sizes=tuple(tuple(a) for a in c.anchor_sizes) or None,
            min_size=min_size,
            max_size=max_size,
            rpn_pre_nms_top_n_train=c.rpn_pre_nms_top_n_train,
            rpn_post_nms_top_n_train=c.rpn_post_nms_top_n_train,
            rpn_pre_nms_top_n_test=c.rpn_pre_nms_top_n_test,
            rpn_post_nms_top_n_test=c.rpn_post_nms_top_n_test,
            box_batch_size_per_image=c.box_batch_size_per_image,
            box_detections_per_img=c.box_detections_per_img,
            mask_head_channels=c.mask_head_channels,
            mask_head=c.mask_head,
            box_head_width=c.box_head_width,
            roi_sampling_ratio=c.roi_sampling_ratio,
            weights=c.weights or None,
            **({"image_mean": (0.0,), "image_std": (1.0,)} if not reads_rgb(c) else {}),
        )

    def datasets(self):
        for f in self.selection.files:
            if mask_method(f) == "none":
                raise GraspDataError(
                    "the detector needs instance masks and this file has none; graspdata capture writes them, "
                    "graspdata convert cornell makes them by background subtraction (docs/train.md)",
                    f.path,
                )
        reader = Reader(self.selection.files)
        train = DetectorScenes(reader, samples_of(self.selection, "train"), self.config, augment=True)
        val = DetectorScenes(reader, samples_of(self.selection, "val"), self.config, augment=False)
        return train, val

    def collate(self, batch):
        return tuple(zip(*batch, strict=True))

    def loss(self, model, batch, device):
        images, targets = to_device(*batch, device)
        losses = model(images, targets)
        total = sum(losses.values())
        return total, {k: float(losses[k].detach()) for k in LOSSES if k in losses}

    def validate(self, model, batches, device):
        metric = ap_metric()
        for images, targets in batches:
            outputs = model([im.to(device) for im in images])
            preds = [metric_prediction(o, self.config.mask_threshold) for o in outputs]
            metric.update(preds, [metric_truth(t) for t in targets])
        return ap_values(metric)

    def conventions(self):
        c = self.config
        return {
            "input": c.input,
            "mask_head": c.mask_head,
            "image_size": list(c.image_size),
            "resize": "fit inside image_size, aspect ratio kept",
            **({"rgb": "rgb / 255"} if reads_rgb(c) else {}),
            "height": f"height above the support fitted to the depth (graspdata.support), divided by "
            f"{HEIGHT_SCALE} m, clamped to [{HEIGHT_CLAMP[0]:g}, {HEIGHT_CLAMP[1]:g}]",
            "height_rule": HEIGHT_RULE,
            "mask_threshold": c.mask_threshold,
            "classes": ["background", "object"],
        }
