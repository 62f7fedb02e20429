"""Feature-pyramid backbones for the detector: torchvision's ResNets and MobileNetV3 with a chosen norm.

torchvision's helpers (`resnet_fpn_backbone`, `mobilenet_backbone`) default to FrozenBatchNorm2d, which with
random weights is no normalisation at all, and fix the FPN at 256 channels; this module builds the same
`BackboneWithFPN` from torchvision's public parts with the norm and the FPN width as arguments (and, for a
narrower ResNet-18 or -34, ResNet's private `_make_layer`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from torch import nn
from torchvision.models import mobilenet_v3_large, resnet18, resnet34, resnet50
from torchvision.models.detection.backbone_utils import BackboneWithFPN
from torchvision.models.resnet import BasicBlock, ResNet
from torchvision.ops.misc import FrozenBatchNorm2d

from train.models.errors import ModelConfigError

RESNETS = {"resnet18_fpn": resnet18, "resnet34_fpn": resnet34, "resnet50_fpn": resnet50}
BACKBONES = (*RESNETS, "mobilenet_v3_fpn")
NARROWS = ("resnet18_fpn", "resnet34_fpn")  # BasicBlock ResNets: backbone_width applies
NORMS = ("batch", "group", "frozen")


def norm_layer(norm: str) -> Callable[[int], nn.Module]:
    """BatchNorm2d; GroupNorm with gcd(32, C) groups (32 on a ResNet, 8 on MobileNet's 24 or 40 channels);
    or FrozenBatchNorm2d, for loaded weights only."""
    if norm == "batch":
        return nn.BatchNorm2d
    if norm == "group":
        return lambda channels: nn.GroupNorm(math.gcd(32, channels), channels)
    if norm == "frozen":
        return FrozenBatchNorm2d
    raise ModelConfigError(f"unknown norm {norm!r} (choose from {', '.join(NORMS)})")


def build_backbone(
    name: str,
    *,
    norm: str,
    in_channels: int,
    trainable_layers: int | None,
    returned_layers: tuple[int, ...] | None,
    fpn_channels: int,
    pretrained: bool,
    width: int = 0,
) -> BackboneWithFPN:
    """The named backbone with an FPN on `returned_layers` (plus a max-pooled top level, "pool").

    trainable_layers counts stages from the top (a ResNet has 5, MobileNetV3-Large 6); None trains all.
    Freezing random weights is refused: only `pretrained` (loaded afterwards) weights may be frozen. width: a
    ResNet-18 or -34's base width (its stages width, 2x, 4x and 8x; 0 keeps torchvision's 64).
    """
    check_width(name, width)
    if name in RESNETS:
        body, stages, names, channels = _resnet(name, norm_layer(norm), in_channels, returned_layers, width)
    elif name == "mobilenet_v3_fpn":
        body, stages, names, channels = _mobilenet(name, norm_layer(norm), in_channels, returned_layers)
    else:
        raise ModelConfigError(f"unknown backbone {name!r} (choose from {', '.join(BACKBONES)})")
    _freeze(stages, len(stages) if trainable_layers is None else trainable_layers, pretrained)
    return BackboneWithFPN(body, {n: str(i) for i, n in enumerate(names)}, channels, fpn_channels)


def _resnet(
    name: str, norm: Callable, in_channels: int, returned: tuple[int, ...] | None, width: int
) -> tuple:
    """The ResNet, its 5 stages, the names of the returned layers and their channels."""
    net = RESNETS[name](weights=None, norm_layer=norm)
    if width not in (0, 64):
        _narrow(net, width)
    net.conv1 = _first_conv(net.conv1, in_channels)
    layers = _check_layers(name, returned or (1, 2, 3, 4), range(1, 5))
    channels = [net.inplanes // 8 * 2 ** (k - 1) for k in layers]  # inplanes = layer4's width
    stages = [nn.ModuleList([net.conv1, net.bn1]), net.layer1, net.layer2, net.layer3, net.layer4]
    return net, stages, [f"layer{k}" for k in layers], channels


def _mobilenet(name: str, norm: Callable, in_channels: int, returned: tuple[int, ...] | None) -> tuple:
    """MobileNetV3-Large's features, its 6 stages (split where it strides), returned names and channels."""
    body = mobilenet_v3_large(weights=None, norm_layer=norm).features
    body[0][0] = _first_conv(body[0][0], in_channels)
    starts = [0] + [i for i, block in enumerate(body) if getattr(block, "_is_cn", False)] + [len(body) - 1]
    layers = _check_layers(name, returned or (len(starts) - 2, len(starts) - 1), range(len(starts)))
    stages = [body[a:b] for a, b in zip(starts, [*starts[1:], len(body)], strict=True)]
    return body, stages, [str(starts[k]) for k in layers], [body[starts[k]].out_channels for k in layers]


def check_width(name: str, width: int) -> None:
    """backbone_width's rule (the model's and the config's): 0 (torchvision's 64), or a whole number of at least 8
    on a BasicBlock ResNet."""
    if width == 0:
        return
    if not isinstance(width, int) or width < 8 or name not in NARROWS:
        raise ModelConfigError(
            f"backbone_width {width!r}: 0 (torchvision's 64) or a whole number of at least 8, on "
            f"{' or '.join(NARROWS)} (the backbone is {name})"
        )


def _narrow(net: ResNet, width: int) -> None:
    """Rebuild a BasicBlock ResNet's stem and four stages at base `width` (torchvision's BasicBlock takes any
    width; its ResNet fixes 64), initialised as torchvision initialises them. This uses ResNet's private
    `_make_layer` and `_norm_layer` (tests/train/test_models.py pins the result against torchvision's own net)."""
    depths = [len(getattr(net, f"layer{k}")) for k in range(1, 5)]
    net.inplanes = width
    net.conv1 = nn.Conv2d(3, width, 7, 2, 3, bias=False)
    net.bn1 = net._norm_layer(width)
    for k, depth in enumerate(depths, 1):
        stage = net._make_layer(BasicBlock, width << (k - 1), depth, stride=1 if k == 1 else 2)
        setattr(net, f"layer{k}", stage)
    net.fc = nn.Linear(8 * width, net.fc.out_features)
    for m in net.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        elif isinstance(m, nn.BatchNorm2d | nn.GroupNorm):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)


def _check_layers(name: str, layers: tuple[int, ...], valid: range) -> tuple[int, ...]:
    if not layers or any(k not in valid for k in layers) or list(layers) != sorted(set(layers)):
        raise ModelConfigError(
            f"returned_layers {tuple(layers)} for {name}: increasing stages in {valid.start}..{valid.stop - 1}"
        )
    return tuple(layers)


def _first_conv(conv: nn.Conv2d, in_channels: int) -> nn.Conv2d:
    """The stem conv for `in_channels` inputs, initialised as torchvision initialises these nets' convs."""
    if in_channels == conv.in_channels:
        return conv
    new = nn.Conv2d(in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding, bias=False)
    nn.init.kaiming_normal_(new.weight, mode="fan_out", nonlinearity="relu")
    return new


def _freeze(stages: list[nn.Module], trainable: int, pretrained: bool) -> None:
    """Freeze all but the top `trainable` stages."""
    if not 0 <= trainable <= len(stages):
        raise ModelConfigError(f"trainable_layers {trainable}: this backbone has {len(stages)} stages")
    if trainable < len(stages) and not pretrained:
        raise ModelConfigError(
            f"trainable_layers {trainable} would freeze randomly initialised layers: pass weights, or train all"
        )
    for stage in stages[: len(stages) - trainable]:
        stage.requires_grad_(False)
