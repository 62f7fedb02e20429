"""A mask branch that sees the other objects in each RoI first, as BCNet's occluder layer does (Ke et al., 2021).

Where an object lies across another, the RoI of the lower one holds both, and a plain mask head tends to give it
the union. Here the mask branch first predicts the pixels of the RoI that belong to other objects (trained on
the other instances' masks), and the instance's own mask is predicted from the RoI's features and that
prediction together. Boxes, proposals and scores are torchvision's.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.models.detection.roi_heads import (
    RoIHeads,
    fastrcnn_loss,
    maskrcnn_inference,
    maskrcnn_loss,
    project_masks_on_boxes,
)

OCCLUDER_CONVS = 2  # the occluder branch's 3x3 convolutions; the instance branch keeps torchvision's four


class OccluderMaskBranch(nn.Module):
    """RoI features (N, C, 14, 14) to instance and other-object logits, each (N, ., 28, 28)."""

    def __init__(self, in_channels: int, width: int, classes: int):
        super().__init__()
        self.occluder = MaskRCNNHeads(in_channels, [width] * OCCLUDER_CONVS, 1)
        self.occluder_logits = MaskRCNNPredictor(width, width, 1)
        self.instance = MaskRCNNHeads(in_channels + width, [width] * 4, 1)
        self.instance_logits = MaskRCNNPredictor(width, width, classes)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        occluder = self.occluder(x)
        instance = self.instance(torch.cat([x, occluder], 1))
        return self.instance_logits(instance), self.occluder_logits(occluder)


class OccluderRoIHeads(RoIHeads):
    """torchvision's box branch with an OccluderMaskBranch for masks; its loss adds `loss_occluder`."""

    def __init__(self, heads: RoIHeads, branch: OccluderMaskBranch):
        super().__init__(
            heads.box_roi_pool,
            heads.box_head,
            heads.box_predictor,
            heads.proposal_matcher.high_threshold,
            heads.proposal_matcher.low_threshold,
            heads.fg_bg_sampler.batch_size_per_image,
            heads.fg_bg_sampler.positive_fraction,
            heads.box_coder.weights,
            heads.score_thresh,
            heads.nms_thresh,
            heads.detections_per_img,
            mask_roi_pool=heads.mask_roi_pool,
        )
        self.mask_branch = branch

    def forward(
        self,
        features: dict[str, Tensor],
        proposals: list[Tensor],
        image_shapes: list[tuple[int, int]],
        targets: list[dict[str, Tensor]] | None = None,
    ) -> tuple[list[dict[str, Tensor]], dict[str, Tensor]]:
        if self.training:
            return [], self._losses(features, proposals, image_shapes, targets)
        logits, deltas = self._boxes(features, proposals, image_shapes)
        boxes, scores, labels = self.postprocess_detections(logits, deltas, proposals, image_shapes)
        masks, _ = self.mask_branch(self.mask_roi_pool(features, boxes, image_shapes))
        probs = maskrcnn_inference(masks, labels)
        return [
            {"boxes": b, "labels": c, "scores": s, "masks": m}
            for b, c, s, m in zip(boxes, labels, scores, probs, strict=True)
        ], {}

    def _boxes(self, features, proposals, image_shapes) -> tuple[Tensor, Tensor]:
        return self.box_predictor(self.box_head(self.box_roi_pool(features, proposals, image_shapes)))

    def _losses(self, features, proposals, image_shapes, targets) -> dict[str, Tensor]:
        proposals, matched, labels, regression = self.select_training_samples(proposals, targets)
        classifier, box_reg = fastrcnn_loss(
            *self._boxes(features, proposals, image_shapes), labels, regression
        )
        positive = [torch.where(k > 0)[0] for k in labels]
        boxes = [p[i] for p, i in zip(proposals, positive, strict=True)]
        owners = [m[i] for m, i in zip(matched, positive, strict=True)]
        masks, occluders = self.mask_branch(self.mask_roi_pool(features, boxes, image_shapes))
        gt_masks = [t["masks"] for t in targets]
        return {
            "loss_classifier": classifier,
            "loss_box_reg": box_reg,
            "loss_mask": maskrcnn_loss(masks, boxes, gt_masks, [t["labels"] for t in targets], owners),
            "loss_occluder": occluder_loss(occluders, boxes, gt_masks, owners),
        }


def other_objects(masks: Tensor) -> Tensor:
    """Per instance (K, H, W), the pixels of every other instance."""
    union = masks.bool().any(0, keepdim=True)
    return (union & ~masks.bool()).to(masks.dtype)


def occluder_loss(
    logits: Tensor, boxes: list[Tensor], gt_masks: list[Tensor], owners: list[Tensor]
) -> Tensor:
    """Binary cross-entropy of the other-object logits against the other instances' masks in each RoI."""
    size = logits.shape[-1]
    targets = [
        project_masks_on_boxes(other_objects(m), b, i, size)
        for m, b, i in zip(gt_masks, boxes, owners, strict=True)
    ]
    target = torch.cat(targets)
    if target.numel() == 0:
        return logits.sum() * 0
    return F.binary_cross_entropy_with_logits(logits[:, 0], target)
