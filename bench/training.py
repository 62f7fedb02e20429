"""Training speed of each network with the demo-cpu preset, next to its data loader's own speed (same run).

Captures a few simulated scenes (train objects, labelled), then for each network: samples/s of training
steps (timings.csv of a short run, after the first logging interval) and samples/s of the DataLoader alone
(the same datasets, sampler, workers and collate, no model). The loader must not be the bottleneck: the
ratio loader / training should be well above 1.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
from torch.utils.data import DataLoader

from train.cli import main as grasp_train
from train.cli import resolve
from train.data.sampler import StepBatches
from train.data.sources import select
from train.tasks import task_class

STEPS = {"detector": 12, "ynet": 40, "qnet": 40, "ggcnn2": 30, "grconvnet": 30}


def capture(folder: Path) -> Path:
    run = [sys.executable, "-m", "graspdata"]
    cap, data = folder / "capture", folder / "bench.h5"
    subprocess.run([*run, "capture", "--scenes", "16", "--seed", "7", "--candidates", "8", "-o", str(cap),
                    "--quiet"], check=True)  # fmt: skip
    subprocess.run([*run, "convert", "sim", str(cap), "-o", str(data), "--quiet"], check=True)
    subprocess.run([*run, "split", str(data), "--kind", "image", "--fractions", "0.75,0.25", "--seed", "0"],
                   check=True, capture_output=True)  # fmt: skip
    return data


def training_rate(net: str, data: Path, out: Path) -> float:
    """Samples/s of a short demo-cpu run, from its timings.csv, the first interval left out (warm-up)."""
    steps = STEPS[net]
    argv = [net, "--preset", "demo-cpu", "--data", str(data), "--out", str(out), "--set", f"steps={steps}",
            f"log_every={steps // 4}", f"val_every={steps}", f"checkpoint_every={steps}", "val_limit=4"]  # fmt: skip
    if grasp_train(argv) != 0:
        raise SystemExit(f"bench/train.py: training {net} failed")
    with (out / "timings.csv").open() as f:
        rows = list(csv.DictReader(f))
    rows = rows[1:] if len(rows) > 1 else rows
    return sum(float(r["samples_per_s"]) for r in rows) / len(rows)


def loader_rate(net: str, data: Path) -> float:
    """Samples/s of the network's DataLoader alone, with the preset's workers and batch size."""
    args = argparse.Namespace(
        preset="demo-cpu", config=None, set=[], data=[str(data)], split=None, device=None
    )
    config, _ = resolve(net, args)
    task = task_class(net)(config, select(config.data, config.split))
    train, _ = task.datasets()
    batches = STEPS[net]
    sampler = StepBatches(len(train), config.batch_size, config.seed, batches)
    loader = DataLoader(train, batch_sampler=sampler, num_workers=config.workers, collate_fn=task.collate)
    it = iter(loader)
    next(it)
    start = time.perf_counter()
    n = sum(1 for _ in it)
    return n * config.batch_size / (time.perf_counter() - start)


def main() -> int:
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU")
    with tempfile.TemporaryDirectory() as tmp:
        data = capture(Path(tmp))
        for net in STEPS:
            train = training_rate(net, data, Path(tmp) / f"run-{net}")
            loader = loader_rate(net, data)
            verdict = "ok" if loader > train else "LOADER IS THE BOTTLENECK"
            print(f"{net:<10} training {train:8.1f} samples/s  |  loader alone {loader:8.1f} samples/s  |  "
                  f"ratio {loader / train:5.1f}x {verdict}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
