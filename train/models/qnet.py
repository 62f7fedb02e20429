"""Q-Net: per-pixel grasp quality of a rectangle's depth crop (the paper's third stage)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from train.models.blocks import ResidualBlock, conv_bn_relu, up_bn_relu
from train.models.init import init_xavier


class QNet(nn.Module):
    """Two stride-2 3x3 conv layers (16, 32), `blocks` residual blocks (32), two transposed convs (32, 16),
    each with BatchNorm and ReLU, and a 3x3 conv to `outputs` sigmoid channels of the input's size: the grasp
    quality, then (outputs 2) the opening as a fraction of its unit (the crop's side by default:
    train.data.qnet.OPENING_REFS).

    The paper gives the widths and the quality output; strides, kernels, the output conv and the opening
    channel are ours. H and W must be multiples of 4 (the two halvings are undone exactly).
    forward: (B, in_channels, H, W) -> (B, outputs, H, W) in [0, 1].
    """

    def __init__(
        self, in_channels: int = 1, channels: tuple[int, int] = (16, 32), blocks: int = 3, outputs: int = 1
    ):
        super().__init__()
        c1, c2 = channels
        self.net = nn.Sequential(
            conv_bn_relu(in_channels, c1, 3, stride=2),
            conv_bn_relu(c1, c2, 3, stride=2),
            *(ResidualBlock(c2) for _ in range(blocks)),
            up_bn_relu(c2, c2),
            up_bn_relu(c2, c1),
            nn.Conv2d(c1, outputs, 3, padding=1),
        )
        init_xavier(self)

    def forward(self, x: Tensor) -> Tensor:
        return torch.sigmoid(self.net(x))
