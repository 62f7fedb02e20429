"""Tiny bundles for the evaluation tests: a data file with a split, a cascade bundle and a peer's bundle.

The networks are trained for 2 steps on tiny settings (test_report.py builds its runs with make_tiny too): what they
predict is arbitrary but deterministic, which is all the tests of the evaluation's plumbing need.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch

from evaluate.cascade import Cascade
from evaluate.rectmetric import split_indices
from graspdata.format import GraspFile
from graspdata.splits import SplitSpec, add_splits
from tests.factories import make_file
from train.cli import main as train_main

SPLIT = "image-50-25-25-seed0"
SIZE = (96, 128)  # the image size the tiny bundles are trained on
BLOB = 40  # the red value of the blob tests.factories.make_sample draws
NETS = {
    "detector": [f"image_size={list(SIZE)}", "batch_size=2", "warmup_steps=1"],
    "ynet": ["fc_width=32", "crop_size=32", "batch_size=8"],
    "qnet": ["crop_size=32", "batch_size=4"],
    "grconvnet": ["crop_size=64", "batch_size=4", "channel_size=8"],
}


@dataclass(frozen=True)
class Tiny:
    data: Path  # 8 samples of 96x128 with instance masks and the split SPLIT
    bundle: Path  # cascade bundle (detector, ynet, qnet)
    peer: Path  # generative bundle (grconvnet)
    runs: dict[str, Path]  # the training run directory of each of NETS


def part_ids(data: Path, part: str = f"{SPLIT}/test") -> list[str]:
    """The sample ids of one split part of a unified file, in file order."""
    with GraspFile(data) as f:
        ids = f.ids
        return [ids[i] for i in split_indices(f, part)]


def _train(root: Path, data: Path, net: str) -> Path:
    out = root / net
    short = ["steps=2", "workers=0", "log_every=1", "val_every=2", "checkpoint_every=2", "val_limit=4"]
    argv = [net, "--preset", "demo-cpu", "--data", str(data), "--out", str(out), "--set", *short, *NETS[net]]
    assert train_main(argv) == 0
    return out


def make_tiny(root: Path) -> Tiny:
    """The tiny data file and the two bundles trained on it, under `root`, on one torch thread."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        data = make_file(root / "tiny.h5", n=8, size=SIZE, instance_mask_method="test")
        add_splits(data, [SplitSpec(kind="image", fractions=(0.5, 0.25, 0.25), seed=0)])
        runs = {net: _train(root, data, net) for net in NETS}
        bundle, peer = root / "bundle", root / "peer"
        cascade = [f"--{n}={runs[n]}" for n in ("detector", "ynet", "qnet")]
        assert train_main(["bundle", *cascade, "-o", str(bundle)]) == 0
        assert train_main(["bundle", "--generative", str(runs["grconvnet"]), "-o", str(peer)]) == 0
    finally:
        torch.set_num_threads(before)
    return Tiny(data, bundle, peer, runs)


def patch_blob_detector(mp: pytest.MonkeyPatch) -> None:
    """A stand-in for the 2-step detector's (arbitrary) detections: Mask R-CNN still runs, and is timed, but
    the image's one object is the factory's blob, so every later stage of the cascade runs on it."""
    real = Cascade._detect

    def detect(self: Cascade, rgb: np.ndarray, filled: np.ndarray) -> list[tuple[np.ndarray, float]]:
        real(self, rgb, filled)
        mask = rgb[..., 0] == BLOB
        return [(mask, 1.0)] if mask.any() else []

    mp.setattr(Cascade, "_detect", detect)
    mp.setattr(Cascade, "_look_again", detect)  # the same stand-in where the first look keeps nothing
