"""A GG-CNN2-style generative grasp network (after dougsm/ggcnn's GGCNN2; written anew)."""

from __future__ import annotations

from torch import Tensor, nn

from train.models.heads import GraspHeads, GraspMaps
from train.models.init import init_xavier


def _conv(c_in: int, c_out: int, kernel: int, dilation: int = 1) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, kernel, padding=kernel // 2 * dilation, dilation=dilation), nn.ReLU(True)]


def _up(c_in: int, c_out: int) -> list[nn.Module]:
    return [nn.ConvTranspose2d(c_in, c_out, 3, stride=2, padding=1, output_padding=1), nn.ReLU(True)]


class GGCNN2(nn.Module):
    """Taken from GG-CNN2: its layout and widths (filters 16, 16, 32, 16): an 11x11 and a 5x5 conv, max
    pooling, two 5x5 convs, max pooling, two 5x5 convs dilated 2 and 4 (a wide receptive field at quarter
    resolution), two stride-2 transposed 3x3 convs back to full size, four 1x1 linear heads; ReLU, no
    BatchNorm; Xavier-uniform init. About 66.7k parameters with one input channel.

    Ours: the heads live in `GraspHeads`, the init zeroes biases (`init_xavier`), and the width head is
    decoded the way the data layer normalised it (`train.models.decode`), not with a fixed x150.
    forward: (B, in_channels, H, W), H and W multiples of 4 -> GraspMaps, each (B, 1, H, W).
    """

    def __init__(self, in_channels: int = 1, filters: tuple[int, int, int, int] = (16, 16, 32, 16)):
        super().__init__()
        f1, f2, f3, f4 = filters
        self.features = nn.Sequential(
            *_conv(in_channels, f1, 11),
            *_conv(f1, f1, 5),
            nn.MaxPool2d(2),
            *_conv(f1, f2, 5),
            *_conv(f2, f2, 5),
            nn.MaxPool2d(2),
            *_conv(f2, f3, 5, dilation=2),
            *_conv(f3, f3, 5, dilation=4),
            *_up(f3, f4),
            *_up(f4, f4),
        )
        self.heads = GraspHeads(f4)
        init_xavier(self)

    def forward(self, x: Tensor) -> GraspMaps:
        return self.heads(self.features(x))
