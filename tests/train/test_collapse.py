"""A peer whose quality map stopped depending on its input is named at the end of its run, not left to score 0%
silently."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable

import pytest
import torch
from torch import nn

from train.cli import main
from train.models.heads import GraspMaps
from train.tasks.generative import COLLAPSED, GRConvNetConfig, GRConvNetTask, quality_input_std
from train.tasks.ynet import YNetTask


def test_the_input_std_is_zero_for_one_map_whatever_the_input_and_the_spread_of_maps_that_differ_by_input():
    structured = torch.linspace(0, 1, 16).reshape(1, 1, 4, 4)
    same = structured.repeat(3, 1, 1, 1)  # spatial structure, the same in each image
    assert quality_input_std(same) < 1e-6
    flat = torch.stack([torch.zeros(1, 4, 4), torch.ones(1, 4, 4)])  # each image constant, the images 0 and 1
    assert quality_input_std(flat) == pytest.approx(0.5)
    moved = torch.zeros(2, 1, 4, 4)  # the same spot, in another place in each image: equal means, equal stds
    moved[0, 0, 0, 0] = moved[1, 0, 3, 3] = 1.0
    assert quality_input_std(moved) == pytest.approx(2 * 0.5 / 16)
    assert math.isnan(quality_input_std(structured))  # one image says nothing


def test_only_an_input_std_below_the_threshold_warns():
    task = GRConvNetTask(GRConvNetConfig())
    assert task.warning({"quality_input_std": COLLAPSED}) is None
    assert task.warning({"quality_input_std": math.nan}) is None
    assert "collapsed network" in task.warning({"quality_input_std": COLLAPSED / 2})
    assert YNetTask.warning(YNetTask(None), {"loss": 0.0}) is None


class Switching(nn.Module):
    """Echoes its input's first channel on the calls `live` says, else outputs one value whatever the input."""

    def __init__(self, live: Callable[[int], bool]):
        super().__init__()
        self.live, self.calls = live, 0
        self.w = nn.Parameter(torch.zeros(()))  # something for the optimiser to hold

    def forward(self, x: torch.Tensor) -> GraspMaps:
        self.calls += 1
        one = (x[:, :1] if self.live(self.calls) else x[:, :1] * 0 + 0.02) + self.w * 0
        return GraspMaps(one, one, one, one)


def _train(tmp_path, data, monkeypatch, model: nn.Module) -> tuple[dict, list[float]]:
    """Three logged steps of `model` as GR-ConvNet: the summary and each step's quality_input_std."""
    monkeypatch.setattr(GRConvNetTask, "model", lambda self: model)
    out = tmp_path / "run"
    argv = ["grconvnet", "--preset", "demo-cpu", "--data", str(data), "--out", str(out), "--set", "steps=3",
            "workers=0", "log_every=1", "val_every=3", "crop_size=64", "batch_size=2"]  # fmt: skip
    assert main(argv) == 0
    with (out / "metrics.csv").open() as f:
        spreads = [float(r["quality_input_std"]) for r in csv.DictReader(f) if r["phase"] == "train"]
    return json.loads((out / "summary.json").read_text()), spreads


def test_a_run_whose_last_steps_are_collapsed_says_so_and_records_it(
    tmp_path, tiny_file, monkeypatch, capsys
):
    summary, spreads = _train(tmp_path, tiny_file, monkeypatch, Switching(lambda call: call == 1))
    assert spreads[0] > 0.2 and max(spreads[1:]) < 1e-6  # alive, then dead: the mean of the rows is not low
    assert (
        "grasp-train: warning: grconvnet: its quality map barely depends on its input"
        in capsys.readouterr().out
    )
    assert "collapsed network" in summary["warning"]


def test_a_run_alive_at_its_last_steps_does_not_warn(tmp_path, tiny_file, monkeypatch, capsys):
    summary, spreads = _train(tmp_path, tiny_file, monkeypatch, Switching(lambda call: call > 1))
    assert spreads[0] < 1e-6 and min(spreads[1:]) > 0.2  # dead at first: the first row is low
    assert "warning" not in capsys.readouterr().out and summary["warning"] is None
