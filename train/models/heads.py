"""The four output maps of the generative peers (GG-CNN2, GR-ConvNet) and the heads that make them."""

from __future__ import annotations

from typing import NamedTuple

from torch import Tensor, nn


class GraspMaps(NamedTuple):
    """Per-pixel outputs, each (B, 1, H, W): grasp quality, cos 2theta, sin 2theta and normalised width.

    All four are linear (no sigmoid, as in both peers); `train.models.decode` turns them into rectangles.
    """

    quality: Tensor
    cos2: Tensor
    sin2: Tensor
    width: Tensor


class GraspHeads(nn.Module):
    """Four 1x1 convolutions over shared features, with optional dropout before each (GR-ConvNet's option)."""

    def __init__(self, channels: int, dropout: float = 0.0):
        super().__init__()
        self.dropout = nn.Dropout(dropout)
        self.heads = nn.ModuleList(nn.Conv2d(channels, 1, 1) for _ in GraspMaps._fields)

    def forward(self, x: Tensor) -> GraspMaps:
        return GraspMaps(*(head(self.dropout(x)) for head in self.heads))
