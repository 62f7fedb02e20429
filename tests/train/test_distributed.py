"""torchrun with 2 CPU processes (gloo): the loss after k steps matches one process with the same global batch."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow


def _losses(run) -> list[float]:
    with (run / "metrics.csv").open() as f:
        return [float(r["loss"]) for r in csv.DictReader(f) if r["phase"] == "train"]


def _train(tmp_path, data, net, name, procs, *sets):
    out = tmp_path / name
    launcher = (
        ["-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={procs}"] if procs > 1 else []
    )
    argv = [sys.executable, *launcher, "-m", "train", net, "--data", str(data), "--out", str(out), "--set",
            "steps=5", "workers=0", "log_every=1", "val_every=5", *sets]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return _losses(out)


def test_two_processes_match_one_without_batchnorm(tmp_path, tiny_file):
    sets = ("batch_size=4", "crop_size=64")
    one = _train(tmp_path, tiny_file, "ggcnn2", "one", 1, *sets)
    two = _train(tmp_path, tiny_file, "ggcnn2", "two", 2, *sets)
    assert len(one) == len(two) == 5
    assert two == pytest.approx(one, rel=1e-4)


def test_two_processes_stay_close_with_batchnorm(tmp_path, tiny_file):
    """BatchNorm normalises each process's half batch on its own: close, not equal."""
    sets = ("batch_size=8", "fc_width=32", "crop_size=32")
    one = _train(tmp_path, tiny_file, "ynet", "one", 1, *sets)
    two = _train(tmp_path, tiny_file, "ynet", "two", 2, *sets)
    assert two == pytest.approx(one, rel=0.05)
    assert two != one


def test_two_processes_with_sync_bn_match_one(tmp_path, tiny_file):
    """sync_bn: BatchNorm normalises with the statistics of the global batch, as the one process does."""
    sets = ("batch_size=8", "fc_width=32", "crop_size=32")
    one = _train(tmp_path, tiny_file, "ynet", "one", 1, *sets)
    two = _train(tmp_path, tiny_file, "ynet", "two", 2, *sets, "sync_bn=true")
    assert len(one) == len(two) == 5
    assert two[0] == pytest.approx(one[0], rel=1e-5)  # the first step, before rounding has compounded
    # AVX512 kernels round the two halves' sums differently: up to 5e-4 after 5 steps, where BatchNorm
    # without the sync moves the losses by 5e-2
    assert two == pytest.approx(one, rel=2e-3)
