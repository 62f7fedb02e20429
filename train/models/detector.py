"""The object detector: torchvision's Mask R-CNN with two classes (background, graspable object).

From scratch by default (no download ever happens unless `weights="torchvision"`); each object detected
comes with its mask's minimum-area rectangle as a grasp rectangle (`graspdata.masks`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor
from torchvision.models.detection import MaskRCNN, MaskRCNN_ResNet50_FPN_Weights
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.ops import MultiScaleRoIAlign

from graspdata.errors import GraspDataError
from graspdata.masks import min_area_rect, points_rect
from train.models.backbones import RESNETS, build_backbone
from train.models.errors import ModelConfigError
from train.models.occluder import OccluderMaskBranch, OccluderRoIHeads
from train.models.weights import load_weights, read_state_dict

NUM_CLASSES = 2  # background, graspable object
BOX_HEAD_WIDTH = 1024  # torchvision's TwoMLPHead width (COCO weights need it)
ROI_SIZES = (7, 14)  # box and mask RoIAlign output sizes, torchvision's
MASK_HEADS = ("standard", "occluder")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
_PREDICTORS = ("roi_heads.box_predictor.", "roi_heads.mask_predictor.mask_fcn_logits.")  # 91 COCO classes


def build_detector(
    backbone: str = "resnet18_fpn",
    *,
    backbone_width: int = 0,
    in_channels: int = 3,
    norm: str = "batch",
    trainable_layers: int | None = None,
    returned_layers: tuple[int, ...] | None = None,
    fpn_channels: int = 256,
    anchor_sizes: tuple[tuple[int, ...], ...] | None = None,
    aspect_ratios: tuple[float, ...] = (0.5, 1.0, 2.0),
    min_size: int | tuple[int, ...] = 800,
    max_size: int = 1333,
    rpn_pre_nms_top_n_train: int = 2000,
    rpn_post_nms_top_n_train: int = 2000,
    rpn_pre_nms_top_n_test: int = 1000,
    rpn_post_nms_top_n_test: int = 1000,
    box_batch_size_per_image: int = 512,
    box_detections_per_img: int = 100,
    mask_head_channels: int = 256,
    mask_head: str = "standard",
    box_head_width: int = BOX_HEAD_WIDTH,
    roi_sampling_ratio: int = 2,
    image_mean: tuple[float, ...] | None = None,
    image_std: tuple[float, ...] | None = None,
    weights: str | Path | None = None,
) -> MaskRCNN:
    """Mask R-CNN on a backbone of `train.models.backbones` (norm "batch", "group", or "frozen" with weights).

    anchor_sizes: one tuple per feature map (the returned layers, then "pool"); by default 32 px doubling per
    level (torchvision's), and torchvision's (32..512) on every level of MobileNet. in_channels > 3 (RGB-D)
    widens the stem conv; the extra channels' image_mean/std default to 0 / 1 (the data layer scales them).
    weights: None (from scratch), "torchvision" (COCO, resnet50_fpn only; downloads) or a state dict PATH.
    mask_head_channels: width of the mask head's four convolutions and its deconvolution (torchvision's 256);
    narrower trains faster on the CPU, but COCO weights fit only 256. box_head_width: the two fully connected
    layers of the box head (torchvision's 1024; COCO weights fit only 1024). roi_sampling_ratio: RoIAlign's
    sampling points per bin and axis (torchvision's 2); 1 makes RoIAlign's backward four times cheaper.
    backbone_width: a ResNet-18 or -34's base width (0: torchvision's 64; narrower is cheaper).
    mask_head: "standard" (torchvision's) or "occluder", whose mask branch first predicts the other objects in
    each RoI (`train.models.occluder`).
    """
    if norm == "frozen" and weights is None:
        raise ModelConfigError("norm 'frozen' on random weights is no normalisation: use 'batch' or 'group'")
    if weights == "torchvision" and (mask_head_channels, box_head_width) != (256, BOX_HEAD_WIDTH):
        raise ModelConfigError(
            "mask_head_channels, box_head_width: torchvision's COCO weights have a 256-channel mask head "
            f"and a {BOX_HEAD_WIDTH}-wide box head"
        )
    if mask_head not in MASK_HEADS:
        raise ModelConfigError(f"mask_head: one of {', '.join(MASK_HEADS)}, not {mask_head!r}")
    if weights == "torchvision" and mask_head != "standard":
        raise ModelConfigError("mask_head: torchvision's COCO weights fit the standard mask head only")
    if weights == "torchvision" and in_channels < 3:
        raise ModelConfigError("weights 'torchvision' need the RGB channels (input rgb or rgbd)")
    coco = _coco_state(backbone, in_channels) if weights == "torchvision" else None
    body = build_backbone(
        backbone,
        norm=norm,
        in_channels=in_channels,
        trainable_layers=trainable_layers,
        returned_layers=returned_layers,
        fpn_channels=fpn_channels,
        pretrained=weights is not None,
        width=backbone_width,
    )
    names = list(body.body.return_layers.values())
    mean, std = _normalisation(in_channels, image_mean, image_std)
    model = MaskRCNN(
        body,
        None,  # the class count is in the predictors below
        min_size=min_size,
        max_size=max_size,
        image_mean=mean,
        image_std=std,
        rpn_anchor_generator=_anchors(backbone, len(names) + 1, anchor_sizes, aspect_ratios),
        rpn_pre_nms_top_n_train=rpn_pre_nms_top_n_train,
        rpn_post_nms_top_n_train=rpn_post_nms_top_n_train,
        rpn_pre_nms_top_n_test=rpn_pre_nms_top_n_test,
        rpn_post_nms_top_n_test=rpn_post_nms_top_n_test,
        box_batch_size_per_image=box_batch_size_per_image,
        box_detections_per_img=box_detections_per_img,
        box_roi_pool=MultiScaleRoIAlign(names, output_size=ROI_SIZES[0], sampling_ratio=roi_sampling_ratio),
        box_head=TwoMLPHead(body.out_channels * ROI_SIZES[0] ** 2, box_head_width),
        box_predictor=FastRCNNPredictor(box_head_width, NUM_CLASSES),
        mask_roi_pool=MultiScaleRoIAlign(names, output_size=ROI_SIZES[1], sampling_ratio=roi_sampling_ratio),
        mask_head=MaskRCNNHeads(body.out_channels, [mask_head_channels] * 4, 1),
        mask_predictor=MaskRCNNPredictor(mask_head_channels, mask_head_channels, NUM_CLASSES),
    )
    if mask_head == "occluder":
        branch = OccluderMaskBranch(body.out_channels, mask_head_channels, NUM_CLASSES)
        model.roi_heads = OccluderRoIHeads(model.roi_heads, branch)
    if coco is not None:
        load_weights(model, coco, "torchvision COCO_V1", missing_ok=_PREDICTORS)
    elif weights is not None:
        load_weights(model, read_state_dict(weights), weights)
    return model


def _anchors(
    backbone: str, levels: int, sizes: tuple[tuple[int, ...], ...] | None, ratios: tuple[float, ...]
) -> AnchorGenerator:
    if sizes is None:  # torchvision's defaults
        sizes = (
            tuple((32 << i,) for i in range(levels))
            if backbone in RESNETS
            else ((32, 64, 128, 256, 512),) * levels
        )
    sizes = tuple(tuple(level) for level in sizes)
    if len(sizes) != levels or len({len(level) for level in sizes}) != 1:
        raise ModelConfigError(
            f"anchor_sizes: {backbone} with these returned_layers has {levels} feature maps (the last is 'pool'):"
            f" give {levels} tuples of sizes, each as long as the others; got {sizes}"
        )
    return AnchorGenerator(sizes, (tuple(ratios),) * levels)


def _normalisation(
    in_channels: int, mean: tuple[float, ...] | None, std: tuple[float, ...] | None
) -> tuple[list[float], list[float]]:
    """ImageNet's mean and std on RGB, 0 and 1 on further channels, unless given."""
    extra = max(in_channels - 3, 0)
    mean = list(mean) if mean is not None else [*IMAGENET_MEAN[:in_channels], *[0.0] * extra]
    std = list(std) if std is not None else [*IMAGENET_STD[:in_channels], *[1.0] * extra]
    if len(mean) != in_channels or len(std) != in_channels:
        raise ModelConfigError(f"image_mean and image_std need {in_channels} values each (one per channel)")
    return mean, std


def _coco_state(backbone: str, in_channels: int) -> dict[str, Tensor]:
    """torchvision's COCO weights less the 91-class predictors, the stem widened by the mean of its RGB."""
    if backbone != "resnet50_fpn":
        raise ModelConfigError(f"weights 'torchvision' exist for resnet50_fpn only, not {backbone}")
    try:
        state = MaskRCNN_ResNet50_FPN_Weights.COCO_V1.get_state_dict(progress=True, check_hash=True)
    except (OSError, RuntimeError) as exc:  # offline, or a download that fails its hash check
        raise GraspDataError(
            f"cannot download torchvision's COCO weights ({exc}); offline, pass weights: PATH to a state dict"
        ) from None
    state = {k: v for k, v in state.items() if not k.startswith(_PREDICTORS)}
    stem = "backbone.body.conv1.weight"
    rgb = state[stem]
    state[stem] = torch.cat([rgb[:, :in_channels], *[rgb.mean(1, keepdim=True)] * max(in_channels - 3, 0)], 1)
    return state


@dataclass(frozen=True)
class Detection:
    """One detected object: mask (H, W) bool, box (4,) x1 y1 x2 y2, score, and rect (5,) the mask's
    minimum-area rectangle as a grasp rectangle closing across its short side (the box's if the mask is empty)."""

    mask: np.ndarray
    box: np.ndarray
    score: float
    rect: np.ndarray


def detections(output: dict[str, Tensor], mask_threshold: float = 0.5) -> list[Detection]:
    """The Detections of one image's eval-mode Mask R-CNN output (its boxes, scores and soft masks)."""
    masks = output["masks"].detach().cpu().numpy()[:, 0] >= mask_threshold
    boxes = output["boxes"].detach().cpu().numpy().astype(np.float32)
    scores = output["scores"].detach().cpu().numpy()
    return [Detection(m, b, float(s), _rect(m, b)) for m, b, s in zip(masks, boxes, scores, strict=True)]


def _rect(mask: np.ndarray, box: np.ndarray) -> np.ndarray:
    rect = min_area_rect(mask)
    if rect is None:
        x1, y1, x2, y2 = box
        rect = points_rect(np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2]]))
    return rect.astype(np.float32)
