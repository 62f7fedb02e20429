"""The GPU recipe of docs/crossval.md ("Reproducing Tables I and II on a GPU"), run at toy size on the CPU: the
simulation runs of every network with `--preset paper`, their bundles, then `grasp-eval crossval --preset paper`
started from them. The networks keep the paper's architectures (ResNet-50-FPN, Y-Net's 4096-wide layers), so
the simulation weights must fit the fine-tuning; only steps, batches and crop sizes shrink."""

from __future__ import annotations

import json

import pytest
import torch

from evaluate.cli import main as eval_main
from graspdata.splits import SplitSpec, add_splits
from tests.factories import make_file
from train.cli import main as train_main

pytestmark = pytest.mark.slow
SHORT = ["steps=2", "val_every=2", "checkpoint_every=2", "log_every=1", "workers=0", "val_limit=2",
         "batch_size=2", "device=cpu"]  # fmt: skip
# The detector at the toy images' own size (not torchvision's 800 px) and crops no larger than them: no key that
# sizes a weight
SMALL = {"detector": ["warmup_steps=1", "image_size=[96,128]"], "ynet": [], "qnet": [], "ggcnn2": ["crop_size=64"],
         "grconvnet": ["crop_size=64"]}  # fmt: skip


def simulation_bundles(root, sim):
    """`grasp-train NET --preset paper` on the simulated file, then the bundles the fine-tuning starts from."""
    runs = {}
    for net, keys in SMALL.items():
        runs[net] = root / "runs" / f"{net}-sim"
        argv = [net, "--preset", "paper", "--data", str(sim), "--out", str(runs[net]), "--set", *SHORT, *keys]
        assert train_main(argv) == 0, net
    cascade = [x for n in ("detector", "ynet", "qnet") for x in (f"--{n}", str(runs[n]))]
    assert train_main(["bundle", *cascade, "-o", str(root / "models/cascade-sim")]) == 0
    for peer in ("ggcnn2", "grconvnet"):
        assert (
            train_main(["bundle", "--generative", str(runs[peer]), "-o", str(root / f"models/{peer}-sim")])
            == 0
        )
    return root / "models"


def test_the_paper_presets_simulation_bundles_start_its_crossval(tmp_path):
    sim = make_file(tmp_path / "sim.h5", n=6, instance_mask_method="test")
    add_splits(sim, [SplitSpec(kind="image", fractions=(0.5, 0.25, 0.25), seed=0)])
    real = make_file(tmp_path / "real.h5", n=6, first=100, instance_mask_method="test")
    add_splits(real, [SplitSpec(kind="image", folds=2, seed=0)])
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        models = simulation_bundles(tmp_path, sim)
        sets = [*SHORT, *(f"{n}.{k}" for n, keys in SMALL.items() for k in keys), "extra_share=0.5",
                f"detector.extra_data=[{sim}]"]  # fmt: skip
        argv = ["crossval", "--data", str(real), "--kind", "image", "--folds", "2", "--nets",
                "cascade,ggcnn2,grconvnet", "--preset", "paper", "--init", f"cascade={models / 'cascade-sim'}",
                "--init", f"ggcnn2={models / 'ggcnn2-sim'}", "--init", f"grconvnet={models / 'grconvnet-sim'}",
                "--extra-data", str(sim), "--device", "cpu", "--quiet", "-o", str(tmp_path / "cv"), "--set", *sets]  # fmt: skip
        assert eval_main(argv) == 0
    finally:
        torch.set_num_threads(before)
    summary = json.loads((tmp_path / "cv" / "crossval.json").read_text())
    assert {m["method"] for m in summary["methods"]} >= {"cascade", "ggcnn2", "grconvnet", "depth heuristic"}
    for net in (
        "detector",
        "ynet",
        "qnet",
        "ggcnn2",
        "grconvnet",
    ):  # each fold started from the simulation run
        config = (tmp_path / "cv" / "fold0" / "runs" / net / "config.yaml").read_text()
        assert "init: " in config and "-sim" in config, net
