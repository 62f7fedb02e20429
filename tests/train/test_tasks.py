"""Every network trains a few steps on tiny data, validates, and bundles into weights that load back."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import torch

from graspdata.format import GraspFile, GraspWriter
from graspdata.splits import SplitSpec, add_splits
from tests.factories import make_sample
from train.bundle import Bundle
from train.cli import main
from train.data.detector import DetectorScenes
from train.data.reader import Reader

SETS = {
    "ynet": ["fc_width=32", "crop_size=32", "batch_size=8"],
    "qnet": ["crop_size=32", "batch_size=4"],
    "ggcnn2": ["crop_size=64", "batch_size=4"],
    "grconvnet": ["crop_size=64", "batch_size=4", "channel_size=8"],
    "detector": ["image_size=[96,128]", "batch_size=2", "warmup_steps=1"],
}


def train(tmp_path, data, net, *extra, preset="demo-cpu"):
    out = tmp_path / net
    argv = [net, "--preset", preset, "--data", str(data), "--out", str(out), "--set", "steps=3", "workers=0",
            "log_every=1", "val_every=3", "checkpoint_every=3", *SETS[net], *extra]  # fmt: skip
    assert main(argv) == 0
    return out


@pytest.mark.parametrize("net", list(SETS))
def test_each_network_trains_validates_and_logs_its_metrics(tmp_path, tiny_file, net):
    run = train(tmp_path, tiny_file, net)
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    train_rows = [r for r in rows if r["phase"] == "train"]
    val = [r for r in rows if r["phase"] == "val"]
    assert len(train_rows) == 3 and len(val) == 1
    assert all(math.isfinite(float(r["loss"])) for r in train_rows)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["step"] == 3 and summary["data"]["image_sizes"] == [[96, 128]]
    assert summary["best_metric"] in val[0] and val[0][summary["best_metric"]] != ""


def test_the_detector_trains_in_bfloat16_and_channels_last_keeping_float32_weights(tmp_path, tiny_file):
    run = train(tmp_path, tiny_file, "detector", "cpu_amp=true", "channels_last=true")
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert all(math.isfinite(float(r["loss"])) for r in rows if r["phase"] == "train")
    weights = torch.load(run / "checkpoints" / "last.pt", weights_only=True)["model"]
    assert {v.dtype for v in weights.values() if v.is_floating_point()} == {torch.float32}
    stem = weights["backbone.body.conv1.weight"]
    assert stem.is_contiguous(memory_format=torch.channels_last) and not stem.is_contiguous()


def test_a_cascade_bundle_loads_each_network_with_its_conventions(tmp_path, tiny_file):
    runs = {net: train(tmp_path, tiny_file, net) for net in ("detector", "ynet", "qnet")}
    out = tmp_path / "bundle"
    argv = ["bundle", *(f"--{n}={p}" for n, p in runs.items()), "-o", str(out)]
    assert main(argv) == 0
    assert not any(p.suffix in (".pt", ".pkl") for p in out.iterdir())
    bundle = Bundle(out)
    assert bundle.kind == "cascade" and set(bundle.networks) == {"detector", "ynet", "qnet"}
    ynet = bundle.model("ynet")
    assert ynet(torch.zeros(2, 3, 32, 32)).shape == (2, 180)
    assert bundle.conventions("qnet")["crop_size"] == 32
    detector = bundle.model("detector")
    assert {"boxes", "masks", "scores"} <= set(detector([torch.zeros(4, 96, 128)])[0])


def test_an_occluder_mask_head_logs_its_loss_and_bundles(tmp_path, tiny_file):
    run = train(tmp_path, tiny_file, "detector", "mask_head=occluder")
    with (run / "metrics.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] == "train"]
    assert all(math.isfinite(float(r["loss_occluder"])) for r in rows)
    detector = tmp_path / "cascade"
    runs = {net: train(tmp_path, tiny_file, net) for net in ("ynet", "qnet")} | {"detector": run}
    assert main(["bundle", *(f"--{n}={p}" for n, p in runs.items()), "-o", str(detector)]) == 0
    model = Bundle(detector).model("detector")
    assert type(model.roi_heads).__name__ == "OccluderRoIHeads"
    assert {"boxes", "masks", "scores"} <= set(model([torch.zeros(4, 96, 128)])[0])


def test_a_peer_bundle_and_bundle_mistakes(tmp_path, tiny_file, capsys):
    run = train(tmp_path, tiny_file, "grconvnet")
    assert main(["bundle", "--generative", str(run), "-o", str(tmp_path / "peer")]) == 0
    maps = Bundle(tmp_path / "peer").model("grconvnet")(torch.zeros(1, 4, 64, 64))
    assert len(maps) == 4 and maps[0].shape == (1, 1, 64, 64)
    capsys.readouterr()
    assert main(["bundle", "--ynet", str(run), "-o", str(tmp_path / "x")]) == 2
    assert "needs --detector, --qnet" in capsys.readouterr().err
    assert main(["bundle", "--generative", str(run), "-o", str(tmp_path / "peer")]) == 2
    assert "already exists" in capsys.readouterr().err
    (tmp_path / "peer" / "bundle.json").write_text(json.dumps({"format": "graspkit-bundle", "version": 99}))
    with pytest.raises(Exception, match="bundle version 99 is not supported"):
        Bundle(tmp_path / "peer")


def _file_without(tmp_path, name, **change):
    path = tmp_path / f"{name}.h5"
    method = "none" if change.get("no_masks") else "test"
    with GraspWriter(
        path, (96, 128), depth_kind="camera_z", sources=[{"kind": "test"}], instance_mask_method=method
    ) as w:
        for i in range(8):
            s = make_sample(i, (96, 128), **change.get("counts", {}))
            if change.get("no_masks"):
                s.instance_mask = None
            w.append(s.complete())
    add_splits(path, [SplitSpec(kind="image", fractions=(0.5, 0.25, 0.25), seed=0)])
    return path


def test_data_lacking_what_a_network_needs_is_one_line(tmp_path, capsys):
    no_pos = _file_without(tmp_path, "nopos", counts={"n_pos": 0})
    no_masks = _file_without(tmp_path, "nomasks", no_masks=True)
    for net, data, message in (
        ("ynet", no_pos, "no positive grasps"),
        ("detector", no_masks, "instance masks"),
    ):
        capsys.readouterr()
        argv = [
            net,
            "--data",
            str(data),
            "--out",
            str(tmp_path / f"run-{net}"),
            "--set",
            "steps=1",
            *SETS[net],
        ]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and str(data) in err and err.count("\n") == 1


def test_an_unknown_split_lists_the_files_splits(tmp_path, tiny_file, capsys):
    argv = [
        "ynet",
        "--data",
        str(tiny_file),
        "--split",
        "nope",
        "--out",
        str(tmp_path / "r"),
        "--set",
        "steps=1",
    ]
    assert main(argv) == 2
    assert "no split 'nope' (the file has: image-50-25-25-seed0)" in capsys.readouterr().err
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())


def test_train_on_one_file_and_validate_on_another(tmp_path, tiny_file):
    """Q-Net trains on the train part of tiny_file (6 samples) and validates on all of another file (5 samples,
    ids of its own); each sample holds one object with positive grasps, so the items count the samples."""
    other = tmp_path / "other.h5"
    with GraspWriter(
        other, (96, 128), depth_kind="camera_z", sources=[{"kind": "test"}], instance_mask_method="test"
    ) as w:
        for i in range(100, 105):
            w.append(make_sample(i, (96, 128)).complete())
    run = train(tmp_path, tiny_file, "qnet", f"val_data=[{other}]", "split=image-50-25-25-seed0")
    data = json.loads((run / "summary.json").read_text())["data"]
    assert data["files"] == [str(tiny_file), str(other)]
    assert (data["train_items"], data["val_items"]) == (6, 5)


def test_a_height_only_detector_reads_the_rgbd_inputs_height_channel(tmp_path, tiny_file):
    others = {net: train(tmp_path, tiny_file, net) for net in ("ynet", "qnet")}
    bundles = {}
    for kind in ("rgbd", "height"):
        run = train(tmp_path / kind, tiny_file, "detector", f"input={kind}")
        out = tmp_path / f"bundle-{kind}"
        assert (
            main(["bundle", f"--detector={run}", *(f"--{n}={p}" for n, p in others.items()), "-o", str(out)])
            == 0
        )
        bundles[kind] = Bundle(out)
    with GraspFile(tiny_file) as f:
        images = {
            kind: DetectorScenes(Reader([f]), np.array([[0, 0]]), b.config("detector"), augment=False)[
                (0, 0)
            ][0]
            for kind, b in bundles.items()
        }
    assert images["height"].shape[0] == 1 and torch.equal(images["height"][0], images["rgbd"][3])
    model = bundles["height"].model("detector")
    assert model.backbone.body.conv1.in_channels == 1
    assert model.transform.image_mean == [0.0] and model.transform.image_std == [1.0]
