import numpy as np
import pytest
import torch
from safetensors.torch import save_file
from torch import nn
from torchvision.models.detection import MaskRCNN_ResNet50_FPN_Weights, maskrcnn_resnet50_fpn
from torchvision.ops.misc import FrozenBatchNorm2d

from graspdata.errors import GraspDataError
from graspdata.geometry import angle_diff
from graspdata.labels import label_maps
from train.models.decode import decode_maps, encode_maps
from train.models.detector import build_detector, detections
from train.models.errors import ModelConfigError
from train.models.ggcnn2 import GGCNN2
from train.models.grconvnet import GRConvNet
from train.models.heads import GraspMaps
from train.models.qnet import QNet
from train.models.ynet import YNet

# The CPU recipe measured in shared/notes/training.md, at a test-sized input.
RECIPE = dict(
    backbone="resnet18_fpn",
    returned_layers=(1, 2, 3),
    fpn_channels=128,
    anchor_sizes=((14, 20), (28, 40), (56, 80), (112, 160)),
    min_size=128,
    max_size=160,
    rpn_pre_nms_top_n_train=600,
    rpn_post_nms_top_n_train=300,
    rpn_pre_nms_top_n_test=300,
    rpn_post_nms_top_n_test=100,
    box_batch_size_per_image=64,
    box_detections_per_img=20,  # not the recipe's: fewer masks to paste in a test
)


@pytest.fixture(autouse=True)
def _seeded():
    """Every model test starts from the same torch seed (the package conftest sets one thread)."""
    torch.manual_seed(0)


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def image_and_target(channels: int = 3) -> tuple[torch.Tensor, dict]:
    mask = torch.zeros(1, 128, 160, dtype=torch.uint8)
    mask[0, 40:70, 50:100] = 1
    target = {"boxes": torch.tensor([[50.0, 40.0, 100.0, 70.0]]), "labels": torch.tensor([1]), "masks": mask}
    return torch.rand(channels, 128, 160), target


def train_step(model: nn.Module, channels: int = 3) -> dict[str, torch.Tensor]:
    image, target = image_and_target(channels)
    model.train()
    losses = model([image], [target])
    sum(losses.values()).backward()
    return losses


# --- detector ----------------------------------------------------------------------------------------------


def test_recipe_detector_layout():
    model = build_detector(**RECIPE)
    features = model.backbone(torch.rand(1, 3, 128, 160))
    assert {k: tuple(v.shape[1:]) for k, v in features.items()} == {
        "0": (128, 32, 40),
        "1": (128, 16, 20),
        "2": (128, 8, 10),
        "pool": (128, 4, 5),
    }
    assert not any(name.startswith("body.layer4") for name, _ in model.backbone.named_parameters())
    assert model.rpn.anchor_generator.num_anchors_per_location() == [6] * 4
    assert model.roi_heads.box_roi_pool.featmap_names == ["0", "1", "2"]
    assert model.rpn._pre_nms_top_n == {"training": 600, "testing": 300}
    assert model.rpn._post_nms_top_n == {"training": 300, "testing": 100}
    assert model.roi_heads.fg_bg_sampler.batch_size_per_image == 64
    assert model.roi_heads.box_predictor.cls_score.out_features == 2


def test_recipe_detector_trains_and_predicts():
    model = build_detector(**RECIPE)
    losses = train_step(model)
    assert set(losses) == {
        "loss_classifier",
        "loss_box_reg",
        "loss_mask",
        "loss_objectness",
        "loss_rpn_box_reg",
    }
    assert all(torch.isfinite(v) for v in losses.values())
    assert model.backbone.body.conv1.weight.grad.abs().sum() > 0
    model.eval()
    with torch.no_grad():
        (out,) = model([torch.rand(3, 128, 160)])
    assert set(out) == {"boxes", "labels", "scores", "masks"}
    assert out["masks"].shape[1:] == (1, 128, 160)


@pytest.mark.parametrize("backbone", ["resnet18_fpn", "resnet34_fpn", "mobilenet_v3_fpn"])
@pytest.mark.parametrize("norm", ["batch", "group"])
def test_from_scratch_has_no_frozen_batchnorm(backbone, norm):
    model = build_detector(backbone, norm=norm, min_size=128, max_size=160)
    kinds = {type(m) for m in model.backbone.modules()}
    assert FrozenBatchNorm2d not in kinds
    assert (nn.GroupNorm if norm == "group" else nn.BatchNorm2d) in kinds
    assert all(p.requires_grad for p in model.parameters())
    groups = [m for m in model.modules() if isinstance(m, nn.GroupNorm)]
    assert all(m.num_channels % m.num_groups == 0 for m in groups)


def test_a_narrower_resnet18_has_its_widths_a_quarter_of_the_weights_and_trains():
    full, narrow = (
        build_detector("resnet18_fpn", backbone_width=w, in_channels=4, returned_layers=(1, 2, 3), fpn_channels=64,
                       min_size=128, max_size=160)
        for w in (0, 32)
    )  # fmt: skip
    features = narrow.backbone.body(torch.rand(1, 4, 128, 160))
    assert [tuple(f.shape[1:]) for f in features.values()] == [(32, 32, 40), (64, 16, 20), (128, 8, 10)]
    assert narrow.backbone.body.conv1.weight.shape == (32, 4, 7, 7)
    count = [sum(p.numel() for p in m.backbone.body.parameters()) for m in (full, narrow)]
    assert 0.2 < count[1] / count[0] < 0.3  # conv weights scale with the width squared
    narrow.train()
    target = {"boxes": torch.tensor([[20.0, 30.0, 80.0, 90.0]]), "labels": torch.tensor([1]),
              "masks": torch.zeros(1, 128, 160, dtype=torch.uint8)}  # fmt: skip
    target["masks"][0, 30:90, 20:80] = 1
    sum(narrow([torch.rand(4, 128, 160)], [target]).values()).backward()
    assert narrow.backbone.body.layer1[0].conv1.weight.grad.abs().sum() > 0


def test_backbone_width_64_is_torchvisions_own_resnet():
    ours = build_detector("resnet18_fpn", backbone_width=64).state_dict()
    theirs = build_detector("resnet18_fpn").state_dict()
    assert {k: v.shape for k, v in ours.items()} == {k: v.shape for k, v in theirs.items()}


@pytest.mark.parametrize(
    ("backbone", "width"),
    [("resnet50_fpn", 32), ("mobilenet_v3_fpn", 32), ("resnet18_fpn", 4), ("resnet18_fpn", -8)],
)
def test_backbone_width_is_refused_where_it_does_not_apply(backbone, width):
    with pytest.raises(ModelConfigError, match="backbone_width"):
        build_detector(backbone, backbone_width=width, min_size=128, max_size=160)


def test_mobilenet_has_three_feature_maps_and_runs():
    model = build_detector("mobilenet_v3_fpn", min_size=128, max_size=160, box_detections_per_img=20)
    assert list(model.backbone(torch.rand(1, 3, 128, 160))) == ["0", "1", "pool"]
    assert len(model.rpn.anchor_generator.sizes) == 3
    model.eval()
    with torch.no_grad():
        assert "masks" in model([torch.rand(3, 128, 160)])[0]


@pytest.fixture(scope="module")
def coco_like_state() -> dict[str, torch.Tensor]:
    """torchvision's own maskrcnn_resnet50_fpn layout with 91 classes, at random (what COCO_V1 holds)."""
    return maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=91).state_dict()


def test_resnet50_is_torchvisions_layout(coco_like_state):
    ours = build_detector("resnet50_fpn").state_dict()
    assert set(ours) == set(coco_like_state)
    differ = {k for k in ours if ours[k].shape != coco_like_state[k].shape}
    assert differ and all(
        k.startswith(("roi_heads.box_predictor", "roi_heads.mask_predictor")) for k in differ
    )


def test_torchvision_weights_widen_the_stem_for_rgbd(coco_like_state, monkeypatch):
    state = {k: v.clone() for k, v in coco_like_state.items() if "num_batches_tracked" not in k}  # as COCO_V1
    monkeypatch.setattr(MaskRCNN_ResNet50_FPN_Weights, "get_state_dict", lambda self, **kw: state)
    model = build_detector("resnet50_fpn", in_channels=4, weights="torchvision", trainable_layers=3)
    stem, rgb = model.backbone.body.conv1.weight, state["backbone.body.conv1.weight"]
    assert torch.equal(stem[:, :3], rgb) and torch.allclose(stem[:, 3], rgb.mean(1))
    assert torch.equal(
        model.backbone.fpn.layer_blocks[0][0].weight, state["backbone.fpn.layer_blocks.0.0.weight"]
    )
    assert not model.backbone.body.layer1[0].conv1.weight.requires_grad
    assert model.backbone.body.layer2[0].conv1.weight.requires_grad


def test_narrow_heads_and_one_sample_per_bin():
    model = build_detector(**RECIPE, mask_head_channels=32, box_head_width=64, roi_sampling_ratio=1)
    heads = model.roi_heads
    assert heads.box_head.fc6.weight.shape == (64, 128 * 7 * 7)
    assert heads.box_predictor.cls_score.in_features == 64
    assert heads.mask_head[0][0].out_channels == 32 and heads.mask_predictor.conv5_mask.in_channels == 32
    assert heads.box_roi_pool.sampling_ratio == heads.mask_roi_pool.sampling_ratio == 1
    assert all(torch.isfinite(v) for v in train_step(model).values())
    default = build_detector(**RECIPE).roi_heads
    assert default.box_head.fc6.out_features == 1024 and default.box_roi_pool.sampling_ratio == 2


@pytest.mark.parametrize("head", [dict(mask_head_channels=64), dict(box_head_width=512)])
def test_coco_weights_need_torchvisions_head_widths(head):
    with pytest.raises(ModelConfigError, match="COCO weights have a 256-channel mask head"):
        build_detector("resnet50_fpn", weights="torchvision", **head)


def test_torchvision_weights_offline_or_elsewhere_is_one_line(monkeypatch):
    def offline(self, **kwargs):
        raise OSError("<urlopen error [Errno -3] Temporary failure in name resolution>")

    monkeypatch.setattr(MaskRCNN_ResNet50_FPN_Weights, "get_state_dict", offline)
    with pytest.raises(GraspDataError, match=r"cannot download torchvision's COCO weights.*weights: PATH"):
        build_detector("resnet50_fpn", weights="torchvision")
    with pytest.raises(ModelConfigError, match="resnet50_fpn only"):
        build_detector("resnet18_fpn", weights="torchvision")


@pytest.mark.parametrize("suffix", [".safetensors", ".pt"])
def test_weights_path_round_trip(tmp_path, suffix):
    source = build_detector(**RECIPE)
    path = tmp_path / f"detector{suffix}"
    if suffix == ".safetensors":
        save_file({k: v.contiguous() for k, v in source.state_dict().items()}, path)
    else:
        torch.save({"model": source.state_dict(), "step": 7}, path)  # a training checkpoint
    loaded = build_detector(**RECIPE, weights=path).state_dict()
    assert all(torch.equal(v, loaded[k]) for k, v in source.state_dict().items())


def test_weights_that_do_not_fit_are_one_line(tmp_path):
    path = tmp_path / "r18.safetensors"
    save_file(build_detector(**RECIPE).state_dict(), path)
    with pytest.raises(GraspDataError) as info:
        build_detector(**{**RECIPE, "fpn_channels": 64}, weights=path)
    message = str(info.value)
    assert message.startswith(str(path)) and "of another shape" in message and "\n" not in message
    pickled = tmp_path / "model.pt"
    torch.save(nn.Linear(2, 2), pickled)  # a whole pickled module, as the peers save them
    with pytest.raises(GraspDataError, match="cannot read weights") as info:
        build_detector(**RECIPE, weights=pickled)
    assert "\n" not in str(info.value)
    with pytest.raises(GraspDataError, match="cannot read weights"):
        build_detector(**RECIPE, weights=tmp_path / "missing.safetensors")


def test_rgbd_detector():
    model = build_detector(**RECIPE, in_channels=4)
    assert model.backbone.body.conv1.weight.shape == (64, 4, 7, 7)
    assert model.transform.image_mean == [0.485, 0.456, 0.406, 0.0]
    assert model.transform.image_std == [0.229, 0.224, 0.225, 1.0]
    assert all(torch.isfinite(v) for v in train_step(model, channels=4).values())
    model.eval()
    with torch.no_grad():
        assert model([torch.rand(4, 128, 160)])[0]["boxes"].shape[1] == 4


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(backbone="vgg16"), "unknown backbone"),
        (dict(norm="frozen"), "no normalisation"),
        (dict(norm="layer"), "unknown norm"),
        (dict(trainable_layers=3), "freeze randomly initialised"),
        (dict(returned_layers=(0, 1)), "returned_layers"),
        (dict(anchor_sizes=((32,), (64,))), "5 feature maps"),
        (dict(backbone="mobilenet_v3_fpn", anchor_sizes=((32,),) * 5), "3 feature maps"),
        (dict(in_channels=4, image_mean=(0.5, 0.5, 0.5)), "4 values"),
    ],
)
def test_bad_detector_arguments(kwargs, message):
    with pytest.raises(ModelConfigError, match=message):
        build_detector(**kwargs)


def test_detections_carry_the_masks_rectangle():
    masks = torch.zeros(2, 1, 60, 80)
    masks[0, 0, 20:30, 10:70] = 0.9  # a horizontal bar: the fingers close along v
    output = {
        "boxes": torch.tensor([[10.0, 20.0, 70.0, 30.0], [5.0, 5.0, 15.0, 45.0]]),
        "scores": torch.tensor([0.9, 0.4]),
        "labels": torch.tensor([1, 1]),
        "masks": masks,
    }
    first, second = detections(output)
    assert first.mask.dtype == bool and first.mask.sum() == 600 and first.score == pytest.approx(0.9)
    assert np.allclose(first.rect, [39.5, 24.5, np.pi / 2, 10, 60])
    assert not second.mask.any()  # empty after thresholding: the box's rectangle, closing along u
    assert np.allclose(second.rect, [10, 25, 0, 10, 40])
    assert detections(output, mask_threshold=0.95)[0].rect[3] == 10  # from the box


# --- Y-Net, Q-Net, peers -----------------------------------------------------------------------------------


def test_ynet_is_the_papers_net():
    net = YNet()
    convs = [m for m in net.features.modules() if isinstance(m, nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 32, 64, 128]
    assert sum(isinstance(m, nn.BatchNorm2d) for m in net.modules()) == 4
    fc, out = [m for m in net.classifier if isinstance(m, nn.Linear)]
    assert (fc.in_features, fc.out_features, out.out_features) == (128 * 7 * 7, 4096, 180)
    assert net(torch.rand(2, 3, 112, 112)).shape == (2, 180)


def test_ynet_options():
    net = YNet(fc_width=512, in_channels=4, input_size=64, dropout=0.5)
    assert net(torch.rand(3, 4, 64, 64)).shape == (3, 180)
    assert n_params(net) < n_params(YNet(fc_width=512))
    norms = [sum(isinstance(m, nn.BatchNorm1d) for m in YNet(fc_norm=f).modules()) for f in (True, False)]
    assert norms == [1, 0]
    with pytest.raises(ValueError, match="multiple of 16"):
        YNet(input_size=100)


@pytest.mark.parametrize("make", [YNet, QNet, GGCNN2, GRConvNet])
def test_xavier_init_everywhere(make):
    layers = [m for m in make().modules() if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d, nn.Linear))]
    for layer in layers:
        fan_in, fan_out = nn.init._calculate_fan_in_and_fan_out(layer.weight)
        assert layer.weight.abs().max() <= np.sqrt(6 / (fan_in + fan_out)) + 1e-6
        assert layer.bias is None or not layer.bias.any()


@pytest.mark.parametrize("size", [(32, 32), (36, 44), (100, 60)])
def test_qnet_shapes(size):
    net = QNet()
    assert [m.out_channels for m in net.modules() if isinstance(m, nn.ConvTranspose2d)] == [32, 16]
    out = net(torch.randn(2, 1, *size))
    assert out.shape == (2, 1, *size) and out.min() >= 0 and out.max() <= 1


def test_ggcnn2_matches_its_peer_in_size():
    assert n_params(GGCNN2()) == 66_676  # GG-CNN2's count with one input channel


@pytest.mark.parametrize("size", [224, 300])
def test_generative_shapes(size):
    for net, channels in [(GGCNN2(), 1), (GRConvNet(in_channels=4), 4)]:
        with torch.no_grad():
            maps = net(torch.rand(1, channels, size, size))
        assert isinstance(maps, GraspMaps)
        assert all(m.shape == (1, 1, size, size) for m in maps)


def test_grconvnet_size_and_dropout():
    assert 1.85e6 < n_params(GRConvNet(in_channels=4, channel_size=32)) < 1.95e6
    for channels in (1, 3):
        assert GRConvNet(in_channels=channels)(torch.rand(1, channels, 32, 32)).width.shape == (1, 1, 32, 32)
    net = GRConvNet(in_channels=4, dropout=0.5)
    x = torch.rand(1, 4, 64, 64)
    net.train()
    assert not torch.equal(net(x).quality, net(x).quality)
    net.eval()
    assert torch.equal(net(x).quality, net(x).quality)


# --- decoding ----------------------------------------------------------------------------------------------

RECTS = np.array(
    [
        [50.0, 40.0, np.deg2rad(1), 30, 10],
        [120.5, 45.0, np.deg2rad(179), 24, 9],
        [60.0, 100.5, np.deg2rad(90), 36, 12],
        [130.0, 110.0, np.deg2rad(134), 27, 10],
    ]
)


def test_decode_round_trip():
    quality, angle, width = label_maps(RECTS, np.ones(4, bool), (150, 180), mode="center-third")
    rects, scores = decode_maps(
        *encode_maps(quality, angle, width, width_scale=60), width_scale=60, num_peaks=10
    )
    assert len(rects) == 4 and np.all(np.diff(scores) <= 0)
    for truth in RECTS:
        got = rects[np.argmin(np.hypot(rects[:, 0] - truth[0], rects[:, 1] - truth[1]))]
        assert np.hypot(got[0] - truth[0], got[1] - truth[1]) <= 1.0
        assert np.degrees(angle_diff(got[2], truth[2])) < 1.0
        assert abs(got[3] - truth[3]) < 1.0 and got[4] == pytest.approx(got[3] / 2)


def test_decode_keeps_the_best_peaks_only():
    quality, angle, width = label_maps(RECTS, np.ones(4, bool), (150, 180), mode="center-third")
    maps = encode_maps(quality, angle, width, width_scale=60)
    rects, scores = decode_maps(*maps, width_scale=60, num_peaks=2)
    assert len(rects) == 2 and scores.dtype == np.float32 and rects.dtype == np.float32
    empty, none = decode_maps(*(np.zeros((64, 64)),) * 4, width_scale=60)
    assert empty.shape == (0, 5) and none.shape == (0,)


def test_decode_without_a_threshold_gives_the_best_peaks_below_it():
    """What a peer falls back to where no peak clears its threshold (evaluate.peers)."""
    quality, angle, width = label_maps(RECTS, np.ones(4, bool), (150, 180), mode="center-third")
    maps = list(encode_maps(quality, angle, width, width_scale=60))
    full, full_scores = decode_maps(*maps, width_scale=60, num_peaks=2)
    maps[0] = maps[0] * 0.1  # an undertrained quality head: no peak clears 0.2
    none, _ = decode_maps(*maps, width_scale=60, num_peaks=2)
    assert none.shape == (0, 5)
    rects, scores = decode_maps(*maps, width_scale=60, num_peaks=2, threshold=-np.inf)
    np.testing.assert_allclose(rects, full, atol=1e-4)  # the same peaks, each a tenth of the score
    np.testing.assert_allclose(scores, full_scores * 0.1, rtol=1e-4)


def test_decoded_widths_stay_in_the_targets_range_whatever_the_width_head_gives():
    quality = np.zeros((64, 96))
    quality[32, 24] = quality[32, 72] = 1.0
    width = np.where(np.arange(96) < 48, -0.3, 1.7)[None].repeat(64, 0)  # an undertrained head
    rects, _ = decode_maps(quality, np.ones_like(quality), np.zeros_like(quality), width, width_scale=60, num_peaks=2,
                           threshold=0.01)  # fmt: skip
    assert sorted(rects[:, 3].tolist()) == [0.0, 60.0] and (rects[:, 4] >= 0).all()


def test_encode_maps_targets():
    angle = np.array([[255, 0, 45, 90]], np.uint8)
    quality, cos2, sin2, width = encode_maps(
        np.array([[0, 1, 1, 1]], np.uint8), angle, np.array([[0, 30, 90, 150]], np.float16), width_scale=120
    )
    assert np.allclose(cos2, [[0, 1, 0, -1]], atol=1e-6) and np.allclose(sin2, [[0, 0, 1, 0]], atol=1e-6)
    assert np.allclose(width, [[0, 0.25, 0.75, 1.0]]) and quality.dtype == np.float32
