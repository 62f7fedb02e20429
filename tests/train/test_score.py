"""`grasp-train score`: a bundled network's own validation on other samples, the test figure beside the selection
figure; scored on the part that validated its run, it repeats that validation exactly."""

from __future__ import annotations

import csv
import json

import pytest

from graspdata.format import GraspFile
from train import checkpoint
from train.bundle import CASCADE
from train.cli import main
from train.score import FORMAT, score

SETS = {
    "ynet": ["fc_width=32", "crop_size=32", "batch_size=8"],
    "qnet": ["crop_size=32", "batch_size=4"],
    "grconvnet": ["crop_size=64", "batch_size=4", "channel_size=8"],
    "detector": ["image_size=[96,128]", "batch_size=2", "warmup_steps=1"],
}
SPLIT = "image-50-25-25-seed0"


def bundled(tmp_path, data, net: str):
    """A run of `net` (4 steps, validated at 2 and 4 on the split's val part) and its best-checkpoint bundle; a
    cascade bundle takes its other two networks from runs of one step."""

    def train(name: str, *keys: str):
        out = tmp_path / name
        argv = [name, "--preset", "demo-cpu", "--data", str(data), "--split", SPLIT, "--out", str(out),
                "--set", "workers=0", *SETS[name], *keys]  # fmt: skip
        assert main(argv) == 0
        return out

    run = train(net, "steps=4", "log_every=1", "val_every=2", "checkpoint_every=2")
    if net == "grconvnet":
        which = ["--generative", str(run)]
    else:
        runs = {n: run if n == net else train(n, "steps=1") for n in CASCADE}
        which = [x for n, r in runs.items() for x in (f"--{n}", str(r))]
    assert main(["bundle", *which, "-o", str(tmp_path / "bundle")]) == 0
    return run, tmp_path / "bundle"


@pytest.mark.parametrize("net", list(SETS))
def test_scored_on_its_validation_part_a_network_repeats_its_best_validation(tmp_path, tiny_file, net):
    run, bundle = bundled(tmp_path, tiny_file, net)
    record = score(bundle, [net], [str(tiny_file)], f"{SPLIT}/val")["networks"][net]
    best = checkpoint.load(run / "checkpoints" / "best.pt")
    assert record["metrics"][best["metric"]] == best["value"]  # the very number that chose the checkpoint
    with (run / "metrics.csv").open() as f:
        (row,) = [r for r in csv.DictReader(f) if r["phase"] == "val" and int(r["step"]) == best["step"]]
    for metric, value in record["metrics"].items():
        assert float(row[metric]) == pytest.approx(value, rel=1e-5, abs=1e-7), metric
    chosen = record["selection"]
    assert (chosen["metric"], chosen["value"], chosen["step"]) == (
        best["metric"],
        best["value"],
        best["step"],
    )
    assert SPLIT in chosen["split"]


def positives(data, part: str) -> int:
    """The positive grasps of a split part (each one of Y-Net's crops), counted from the file itself."""
    name, _, which = part.partition("/")
    with GraspFile(data) as f:
        return sum(int(f.grasps(int(i)).positive.sum()) for i in f.splits()[name][which])


def test_the_test_part_is_scored_whole_and_the_command_writes_the_record(tmp_path, tiny_file, capsys):
    _, bundle = bundled(tmp_path, tiny_file, "ynet")
    out = tmp_path / "score.json"
    argv = ["score", "--model", str(bundle), "--net", "ynet,qnet", "--data", str(tiny_file), "--split",
            f"{SPLIT}/test", "-o", str(out)]  # fmt: skip
    assert main(argv) == 0
    record = json.loads(out.read_text())
    assert (record["format"], record["split"], list(record["networks"])) == (
        FORMAT,
        f"{SPLIT}/test",
        ["ynet", "qnet"],
    )
    ynet = record["networks"]["ynet"]
    assert ynet["items"] == ynet["available"] == positives(tiny_file, f"{SPLIT}/test") > 0
    assert (ynet["device"], ynet["precision"]) == ("cpu", "float32")
    val = score(bundle, ["ynet"], [str(tiny_file)], f"{SPLIT}/val")["networks"]["ynet"]
    assert val["available"] == positives(tiny_file, f"{SPLIT}/val") and val["metrics"] != ynet["metrics"]
    assert "ynet (" in capsys.readouterr().out


def test_val_limit_caps_the_items_as_in_the_runs_validation(tmp_path, tiny_file, monkeypatch):
    """A bundle whose config validates on 3 items scores 3 of the part's crops, the first of an even spread."""
    _, bundle = bundled(tmp_path, tiny_file, "ynet")
    index = json.loads((bundle / "bundle.json").read_text())
    index["networks"]["ynet"]["config"]["val_limit"] = 3
    (bundle / "bundle.json").write_text(json.dumps(index))
    record = score(bundle, ["ynet"], [str(tiny_file)], f"{SPLIT}/test")["networks"]["ynet"]
    assert record["items"] == 3 < record["available"] == positives(tiny_file, f"{SPLIT}/test")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--net", "peer"], "the bundle has no peer network (it has detector, ynet, qnet)"),
        (["--split", "nope/test"], "no split part nope/test (the file has: image-50-25-25-seed0/"),
        (["--split", SPLIT], f"--split: name the part to score, {SPLIT}/PART"),
    ],
)
def test_a_wrong_network_or_part_is_one_line(tmp_path, tiny_file, capsys, args, message):
    _, bundle = bundled(tmp_path, tiny_file, "qnet")
    capsys.readouterr()
    assert main(["score", "--model", str(bundle), "--data", str(tiny_file), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_folder_that_is_no_bundle_is_one_line(tmp_path, tiny_file, capsys):
    assert main(["score", "--model", str(tmp_path), "--data", str(tiny_file)]) == 2
    assert "not a model bundle" in capsys.readouterr().err


def test_a_network_whose_training_ended_with_a_warning_is_named_when_scored(tmp_path, tiny_file, capsys):
    _, bundle = bundled(tmp_path, tiny_file, "grconvnet")
    record = json.loads((bundle / "bundle.json").read_text())
    record["networks"]["grconvnet"]["summary"]["warning"] = "its quality map barely depends on its input"
    (bundle / "bundle.json").write_text(json.dumps(record))
    capsys.readouterr()
    score(bundle, [], [str(tiny_file)], f"{SPLIT}/test")
    assert capsys.readouterr().err == (
        f"grasp-train: warning: {bundle}: the training of its grconvnet ended with: its quality map barely "
        "depends on its input\n"
    )
