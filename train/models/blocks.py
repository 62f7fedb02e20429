"""Building blocks shared by Q-Net and the GR-ConvNet-style network."""

from __future__ import annotations

from torch import Tensor, nn


def conv_bn_relu(
    c_in: int, c_out: int, kernel: int, stride: int = 1, padding: int | None = None
) -> nn.Sequential:
    """Conv (no bias: BatchNorm follows), BatchNorm, ReLU; padding defaults to 'same' for odd kernels."""
    padding = kernel // 2 if padding is None else padding
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, kernel, stride, padding, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


def up_bn_relu(c_in: int, c_out: int) -> nn.Sequential:
    """Transposed conv doubling H and W exactly (kernel 4, stride 2, padding 1), BatchNorm, ReLU."""
    return nn.Sequential(
        nn.ConvTranspose2d(c_in, c_out, 4, 2, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)
    )


class ResidualBlock(nn.Module):
    """conv3x3-BN-ReLU-conv3x3-BN plus the input (GR-ConvNet's block: no ReLU after the sum)."""

    def __init__(self, channels: int):
        super().__init__()
        self.body = nn.Sequential(
            conv_bn_relu(channels, channels, 3),
            nn.Conv2d(channels, channels, 3, padding=1, bias=False),
            nn.BatchNorm2d(channels),
        )

    def forward(self, x: Tensor) -> Tensor:
        return x + self.body(x)
