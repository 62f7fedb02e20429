"""The occluder-aware mask branch: its targets, its loss, and a box branch that stays torchvision's."""

import pytest
import torch

from tests.train.test_models import RECIPE
from train.models.detector import build_detector
from train.models.errors import ModelConfigError
from train.models.occluder import OccluderMaskBranch, OccluderRoIHeads, occluder_loss, other_objects


@pytest.fixture(autouse=True)
def _seeded():
    torch.manual_seed(0)


def crossed() -> tuple[torch.Tensor, dict]:
    """A bar lying across another, which it cuts in two: the lower one's RoI holds both."""
    masks = torch.zeros(2, 128, 160, dtype=torch.uint8)
    masks[0, 50:70, 30:130] = 1  # the lower bar
    masks[1, 20:100, 70:85] = 1  # the upper one, on top
    masks[0][masks[1].bool()] = 0
    boxes = torch.tensor([[30.0, 50.0, 130.0, 70.0], [70.0, 20.0, 85.0, 100.0]])
    image = torch.zeros(3, 128, 160)
    image[0][masks[0].bool()] = 1.0
    image[1][masks[1].bool()] = 1.0
    return image, {"boxes": boxes, "labels": torch.tensor([1, 1]), "masks": masks}


def test_other_objects_is_every_other_instance():
    _, target = crossed()
    others = other_objects(target["masks"])
    assert torch.equal(others[0], target["masks"][1]) and torch.equal(others[1], target["masks"][0])
    assert other_objects(torch.zeros(0, 8, 8, dtype=torch.uint8)).shape == (0, 8, 8)


def test_occluder_loss_is_low_only_where_the_logits_mark_the_other_object():
    _, target = crossed()
    boxes, owners = [target["boxes"][:1]], [torch.tensor([0])]
    right = torch.full((1, 1, 28, 28), -20.0)
    right[0, 0, :, 11:15] = 20.0  # the upper bar's columns 70-85 of the box 30-130, at 28 bins
    wrong = torch.full((1, 1, 28, 28), -20.0)  # nothing else in the RoI
    assert occluder_loss(right, boxes, [target["masks"]], owners) < occluder_loss(
        wrong, boxes, [target["masks"]], owners
    )
    empty = occluder_loss(torch.zeros(0, 1, 28, 28), [torch.zeros(0, 4)], [target["masks"]], [torch.zeros(0)])
    assert empty == 0


def _shared(standard, occluder):
    """Copy every weight both models have (all but the mask branch) from the standard model."""
    mine = occluder.state_dict()
    mine.update({k: v for k, v in standard.state_dict().items() if k in mine})
    occluder.load_state_dict(mine)


def test_boxes_and_box_losses_are_torchvisions():
    standard, occluder = build_detector(**RECIPE), build_detector(**RECIPE, mask_head="occluder")
    assert isinstance(occluder.roi_heads, OccluderRoIHeads)
    assert occluder.roi_heads.fg_bg_sampler.batch_size_per_image == 64
    assert occluder.roi_heads.detections_per_img == 20
    _shared(standard, occluder)
    image, target = crossed()
    losses = {}
    for name, model in (("standard", standard), ("occluder", occluder)):
        model.train()
        torch.manual_seed(3)
        losses[name] = model([image], [target])
    assert set(losses["occluder"]) == set(losses["standard"]) | {"loss_occluder"}
    for key in ("loss_classifier", "loss_box_reg", "loss_objectness"):
        assert torch.equal(losses["occluder"][key], losses["standard"][key])
    standard.eval(), occluder.eval()
    standard.roi_heads.score_thresh = occluder.roi_heads.score_thresh = 0.0
    with torch.no_grad():
        (a,), (b,) = standard([image]), occluder([image])
    assert len(a["boxes"]) > 0
    assert torch.equal(a["boxes"], b["boxes"]) and torch.equal(a["scores"], b["scores"])
    assert b["masks"].shape == a["masks"].shape


def test_the_instance_mask_reads_the_occluder_branch():
    branch = OccluderMaskBranch(8, 4, 2).eval()
    x = torch.rand(3, 8, 14, 14)
    with torch.no_grad():
        masks, occluders = branch(x)
        assert masks.shape == (3, 2, 28, 28) and occluders.shape == (3, 1, 28, 28)
        branch.occluder[0][0].weight.mul_(2.0)  # the occluder branch's first conv only
        again, _ = branch(x)
    assert not torch.allclose(masks, again)


def test_the_occluder_branch_learns_the_other_object():
    model = build_detector(**{**RECIPE, "fpn_channels": 32}, mask_head_channels=16, mask_head="occluder")
    image, target = crossed()
    optimiser = torch.optim.Adam(model.parameters(), lr=2e-3)
    model.train()
    seen = []
    for _ in range(25):
        losses = model([image], [target])
        optimiser.zero_grad()
        sum(losses.values()).backward()
        optimiser.step()
        seen.append(float(losses["loss_occluder"]))
    assert sum(seen[-5:]) < 0.5 * sum(seen[:5])


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (dict(mask_head="amodal"), "mask_head: one of standard, occluder"),
        (dict(mask_head="occluder", weights="torchvision"), "fit the standard mask head only"),
        (dict(in_channels=1, weights="torchvision"), "need the RGB channels"),
    ],
)
def test_refused_mask_heads_and_coco_weights_without_rgb(options, message):
    with pytest.raises(ModelConfigError, match=message):
        build_detector(**{**RECIPE, "backbone": "resnet50_fpn"}, **options)
