"""The paper's default initialisation, shared by every network of ours (the detector keeps torchvision's)."""

from __future__ import annotations

from torch import nn

_LAYERS = (nn.Conv2d, nn.ConvTranspose2d, nn.Linear)


def init_xavier(module: nn.Module) -> nn.Module:
    """Xavier-uniform weights (gain 1) and zero biases for every conv, transposed conv and linear layer."""
    for layer in module.modules():
        if isinstance(layer, _LAYERS):
            nn.init.xavier_uniform_(layer.weight)
            if layer.bias is not None:
                nn.init.zeros_(layer.bias)
    return module
