"""A peer whose quality map went constant is named at the end of its run, not left to score 0% silently."""

from __future__ import annotations

import csv
import json

import torch
from torch import nn

from train.cli import main
from train.models.heads import GraspMaps
from train.tasks.generative import COLLAPSED, GRConvNetConfig, GRConvNetTask
from train.tasks.ynet import YNetTask


class Constant(nn.Module):
    """Four maps of one value each, whatever the input: what a network with a dead last layer outputs."""

    def forward(self, x: torch.Tensor) -> GraspMaps:
        one = x[:, :1] * 0 + 0.02
        return GraspMaps(one, one, one, one)


class Echo(nn.Module):
    """The targets themselves (carried in the input)."""

    def forward(self, x: torch.Tensor) -> GraspMaps:
        return GraspMaps(*(x[:, k : k + 1] for k in range(4)))


def _batch() -> dict[str, torch.Tensor]:
    targets = torch.zeros(2, 4, 16, 16)
    targets[:, 0, 4:8, 4:12] = 1.0
    return {"input": targets.clone(), "targets": targets}


def test_the_quality_std_is_zero_for_a_constant_map_and_one_for_the_targets():
    task = GRConvNetTask(GRConvNetConfig())
    _, dead = task.loss(Constant(), _batch(), torch.device("cpu"))
    _, echo = task.loss(Echo(), _batch(), torch.device("cpu"))
    assert (
        dead["quality_std"] < 1e-6
        and abs(echo["quality_std"] - float(_batch()["targets"][:, 0].std())) < 1e-6
    )
    assert set(dead) == set(task.train_metrics[1:])


def test_only_a_spread_below_the_threshold_warns():
    task = GRConvNetTask(GRConvNetConfig())
    assert task.warning({"quality_std": COLLAPSED}) is None
    assert "collapsed network" in task.warning({"quality_std": COLLAPSED / 2})
    assert YNetTask.warning(YNetTask(None), {"loss": 0.0}) is None


def test_a_run_that_ends_collapsed_says_so_and_records_it(tmp_path, tiny_file, monkeypatch, capsys):
    monkeypatch.setattr(GRConvNetTask, "model", lambda self: _Parametrised())
    out = tmp_path / "run"
    argv = ["grconvnet", "--preset", "demo-cpu", "--data", str(tiny_file), "--out", str(out), "--set",
            "steps=2", "workers=0", "log_every=1", "val_every=2", "crop_size=64", "batch_size=2"]  # fmt: skip
    assert main(argv) == 0
    assert "grasp-train: warning: grconvnet: its quality map is nearly constant" in capsys.readouterr().out
    assert "collapsed network" in json.loads((out / "summary.json").read_text())["warning"]
    with (out / "metrics.csv").open() as f:
        stds = [float(r["quality_std"]) for r in csv.DictReader(f) if r["phase"] == "train"]
    assert len(stds) == 2 and max(stds) < 1e-6


class _Parametrised(Constant):
    """Constant, with one weight so that the optimiser has something to hold."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))

    def forward(self, x: torch.Tensor) -> GraspMaps:
        one = x[:, :1] * 0 + 0.02 + self.w * 0
        return GraspMaps(one, one, one, one)
