"""Y-Net: the grasp angle of a rectangle's crop as a 180-way classification (the paper's second stage)."""

from __future__ import annotations

from torch import Tensor, nn

from train.models.blocks import conv_bn_relu
from train.models.init import init_xavier


class YNet(nn.Module):
    """Four 3x3 conv layers (16, 32, 64, 128 kernels) with BatchNorm and ReLU, each followed by 2x2 max
    pooling; one fully connected layer of `fc_width` neurons (BatchNorm unless `fc_norm` is false, ReLU,
    optional dropout); `bins` logits.

    The paper gives the layer widths, not the kernel size or where the last pooling sits: 3x3 kernels and a
    pooling after every conv make the 112 px crop a 7x7x128 map, so FC 4,096 holds 25.7M weights.
    forward: (B, in_channels, input_size, input_size) -> (B, bins) logits; bin k is k degrees.
    """

    def __init__(
        self,
        fc_width: int = 4096,
        in_channels: int = 3,
        input_size: int = 112,
        bins: int = 180,
        channels: tuple[int, ...] = (16, 32, 64, 128),
        dropout: float = 0.0,
        fc_norm: bool = True,
    ):
        super().__init__()
        side, rest = divmod(input_size, 2 ** len(channels))
        if rest or side == 0:
            raise ValueError(f"input_size {input_size} is not a multiple of {2 ** len(channels)}")
        widths = (in_channels, *channels)
        self.features = nn.Sequential(
            *(
                nn.Sequential(conv_bn_relu(a, b, 3), nn.MaxPool2d(2))
                for a, b in zip(widths, channels, strict=False)
            )
        )
        self.classifier = nn.Sequential(
            nn.Flatten(),
            nn.Linear(channels[-1] * side * side, fc_width, bias=not fc_norm),
            nn.BatchNorm1d(fc_width) if fc_norm else nn.Identity(),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
            nn.Linear(fc_width, bins),
        )
        init_xavier(self)

    def forward(self, x: Tensor) -> Tensor:
        return self.classifier(self.features(x))
