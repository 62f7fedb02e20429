"""One task per trainable network: its config, model, datasets, loss and validation metrics."""

from __future__ import annotations

import importlib
from typing import Any

from train.config import RunConfig, build, section
from train.tasks.base import Task

NETS = {
    "detector": "train.tasks.detector:DetectorTask",
    "ynet": "train.tasks.ynet:YNetTask",
    "qnet": "train.tasks.qnet:QNetTask",
    "ggcnn2": "train.tasks.generative:GGCNN2Task",
    "grconvnet": "train.tasks.generative:GRConvNetTask",
}


def task_class(net: str) -> type[Task]:
    module, _, name = NETS[net].partition(":")
    return getattr(importlib.import_module(module), name)


def configured(net: str, sections: dict[str, Any], values: dict[str, Any] | None = None) -> RunConfig:
    """`net`'s checked config: the code's defaults, then its section of a preset or file (`sections`: network ->
    keys, or flat keys), then `values`."""
    return build(task_class(net).Config, {**section(sections, net, tuple(NETS)), **(values or {})})
