"""A GR-ConvNet-style generative residual grasp network (after skumra/robotic-grasping's GenerativeResnet;
written anew)."""

from __future__ import annotations

from torch import Tensor, nn

from train.models.blocks import ResidualBlock, conv_bn_relu, up_bn_relu
from train.models.heads import GraspHeads, GraspMaps
from train.models.init import init_xavier


class GRConvNet(nn.Module):
    """Taken from GenerativeResnet: a 9x9 conv (c), two stride-2 4x4 convs (2c, 4c), five residual blocks
    (4c), two stride-2 transposed 4x4 convs (2c, c), a 9x9 conv (c), BatchNorm and ReLU after each but the
    last, four linear heads with optional dropout, Xavier-uniform init; about 1.9M parameters at c = 32.

    Ours: the transposed convs double the size exactly (theirs overshoot to 225 px and a 2x2 head crops back
    to 224), so the heads are 1x1 and any H, W multiple of 4 works (224 and 300 alike); convs before a
    BatchNorm carry no bias; the width is decoded the way it was normalised (`train.models.decode`).
    in_channels: 1 (depth), 3 (RGB) or 4 (RGB-D). forward: (B, C, H, W) -> GraspMaps, each (B, 1, H, W).
    """

    def __init__(self, in_channels: int = 4, channel_size: int = 32, blocks: int = 5, dropout: float = 0.0):
        super().__init__()
        c = channel_size
        self.features = nn.Sequential(
            conv_bn_relu(in_channels, c, 9),
            conv_bn_relu(c, 2 * c, 4, stride=2, padding=1),
            conv_bn_relu(2 * c, 4 * c, 4, stride=2, padding=1),
            *(ResidualBlock(4 * c) for _ in range(blocks)),
            up_bn_relu(4 * c, 2 * c),
            up_bn_relu(2 * c, c),
            nn.Conv2d(c, c, 9, padding=4),
        )
        self.heads = GraspHeads(c, dropout)
        init_xavier(self)

    def forward(self, x: Tensor) -> GraspMaps:
        return self.heads(self.features(x))
