"""What the training loop needs of a network: the `Task` interface."""

from __future__ import annotations

from typing import Any, ClassVar

import torch
from torch import nn
from torch.utils.data import Dataset, default_collate

from train.config import RunConfig
from train.data.sources import Selection


class Task:
    """A network's training recipe. Subclasses set the class attributes and implement the methods."""

    name: ClassVar[str]
    Config: ClassVar[type[RunConfig]]
    train_metrics: ClassVar[tuple[str, ...]] = ("loss",)  # logged every log_every steps (means)
    val_metrics: ClassVar[tuple[str, ...]] = ("val_loss",)
    best: ClassVar[tuple[str, str]] = ("val_loss", "min")  # default metric and mode for best.pt

    def __init__(self, config: RunConfig, selection: Selection | None = None):
        self.config = config
        self.selection = selection

    def model(self) -> nn.Module:
        raise NotImplementedError

    def datasets(self) -> tuple[Dataset, Dataset]:
        """The train and val datasets; both take (item, position) keys (train.data.sampler)."""
        raise NotImplementedError

    def collate(self, batch: list[Any]) -> Any:
        return default_collate(batch)

    def loss(
        self, model: nn.Module, batch: Any, device: torch.device
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """The loss to minimise on one batch and the values to log (each in train_metrics)."""
        raise NotImplementedError

    def validate(self, model: nn.Module, batches: Any, device: torch.device) -> dict[str, float]:
        """The val_metrics over the validation batches (model in eval mode, no gradients)."""
        raise NotImplementedError

    def warning(self, means: dict[str, float]) -> str | None:
        """What the last logged training means (train_metrics) say is wrong with the run; None when nothing."""
        return None

    def conventions(self) -> dict[str, Any]:
        """What a user of the trained weights must know about the inputs (written into bundles)."""
        return {}
