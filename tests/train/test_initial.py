"""Runs that start from another run's weights (init), train beside extra files (extra_data, extra_share), and
validate without a held-out fold (val_fold false), as the cross-validation and the demo's fine-tuning do."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch

from graspdata.errors import GraspDataError
from graspdata.splits import SplitSpec, add_splits
from tests.factories import make_file
from tests.train.test_tasks import SETS, train
from train.bundle import Bundle
from train.cli import main
from train.initial import check_matches, initial_state


def _weights(run) -> dict[str, torch.Tensor]:
    return torch.load(run / "checkpoints" / "last.pt", weights_only=True)["model"]


def test_a_run_starts_from_a_run_a_bundle_or_a_weights_file(tmp_path, tiny_file):
    first = train(tmp_path / "a", tiny_file, "qnet")
    assert main(["bundle", "--generative", str(train(tmp_path / "p", tiny_file, "grconvnet")), "-o",
                 str(tmp_path / "peer")]) == 0  # fmt: skip
    state = initial_state("qnet", first)
    assert all(torch.equal(state[k], v) for k, v in _weights(first).items())
    zero = train(tmp_path / "b", tiny_file, "qnet", "lr=0.0", f"init={first}")  # lr 0: the weights stay
    for k, v in _weights(zero).items():
        if v.is_floating_point() and "running" not in k:
            assert torch.equal(v, state[k]), k
    peer = initial_state("grconvnet", tmp_path / "peer")
    assert set(peer) == set(Bundle(tmp_path / "peer").model("grconvnet").state_dict())


def test_freeze_bn_keeps_the_starting_statistics_while_the_weights_learn(tmp_path, tiny_file):
    first = train(tmp_path / "a", tiny_file, "grconvnet")
    start = _weights(first)
    # a validation after every step: training mode must come back frozen after each
    runs = {
        f: _weights(
            train(tmp_path / f, tiny_file, "grconvnet", f"init={first}", f"freeze_bn={f}", "val_every=1")
        )
        for f in ("true", "false")
    }
    stats = [k for k in start if "running_" in k]
    assert stats and all(torch.equal(runs["true"][k], start[k]) for k in stats)  # the init's, kept
    assert not all(torch.equal(runs["false"][k], start[k]) for k in stats)  # without it they move
    learned = [k for k in start if k.endswith(".weight") and k.replace("weight", "running_mean") in start]
    assert any(not torch.equal(runs["true"][k], start[k]) for k in learned)  # BatchNorm's scale still learns


@pytest.mark.parametrize(
    "keys, message",
    [(["freeze_bn=true"], "set init too"), (["freeze_bn=true", "sync_bn=true", "init=x"], "set one of them")],
)
def test_freeze_bn_without_init_or_with_sync_bn_is_one_line(tmp_path, tiny_file, capsys, keys, message):
    argv = ["qnet", "--preset", "demo-cpu", "--data", str(tiny_file), "--out", str(tmp_path / "q"), "--set",
            "steps=1", "workers=0", *keys, *SETS["qnet"]]  # fmt: skip
    assert main(argv) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "source, message",
    [("qnet-run", "this run trained qnet, not ynet"), ("nowhere", "neither a bundle, a run directory")],
)
def test_init_from_the_wrong_thing_is_one_line(tmp_path, tiny_file, capsys, source, message):
    train(tmp_path / "q", tiny_file, "qnet")
    path = tmp_path / "q" / "qnet" if source == "qnet-run" else tmp_path / source
    argv = ["ynet", "--preset", "demo-cpu", "--data", str(tiny_file), "--out", str(tmp_path / "y"), "--set",
            "steps=1", "workers=0", f"init={path}", *SETS["ynet"]]  # fmt: skip
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_extra_data_trains_beside_a_fold_and_val_fold_false_trains_every_other_fold(tmp_path):
    real = make_file(tmp_path / "real.h5", n=6)
    add_splits(real, [SplitSpec(kind="image", folds=3, seed=0)])
    sim = make_file(tmp_path / "sim.h5", n=4, first=100)
    run = train(tmp_path, real, "qnet", "split=image-3fold-seed0/fold0")
    assert (
        json.loads((run / "summary.json").read_text())["data"]["train_items"] == 2
    )  # one fold trains, one validates
    both = train(tmp_path / "x", real, "qnet", "split=image-3fold-seed0/fold0", "val_fold=false",
                 "keep_best=false", f"extra_data=[{sim}]", "extra_share=0.5")  # fmt: skip
    data = json.loads((both / "summary.json").read_text())["data"]
    assert (data["train_items"], data["val_items"]) == (
        4 + 4,
        4,
    )  # two real folds and the 4 simulated samples
    argv = ["qnet", "--preset", "demo-cpu", "--data", str(real), "--split", "image-3fold-seed0/fold0", "--out",
            str(tmp_path / "bad"), "--set", "val_fold=false", *SETS["qnet"]]  # fmt: skip
    assert main(argv) == 2  # keep_best would choose on the training part


def test_a_test_part_file_given_as_extra_data_is_refused(tmp_path, capsys):
    real = make_file(tmp_path / "real.h5", n=6)
    add_splits(real, [SplitSpec(kind="image", folds=3, seed=0)])
    argv = ["qnet", "--preset", "demo-cpu", "--data", str(real), "--out", str(tmp_path / "leak"), "--set",
            "split=image-3fold-seed0/fold0", "val_fold=false", "keep_best=false", f"extra_data=[{real}]",
            *SETS["qnet"]]  # fmt: skip
    assert main(argv) == 2
    assert "test samples are also training samples" in capsys.readouterr().err


def test_the_training_stream_draws_its_share_from_the_extra_files(tmp_path):
    from train.config import build
    from train.data.sources import select
    from train.distributed import Dist
    from train.engine import Trainer
    from train.tasks.qnet import QNetConfig, QNetTask

    real = make_file(tmp_path / "real.h5", n=6)
    add_splits(real, [SplitSpec(kind="image", folds=3, seed=0)])
    sim = make_file(tmp_path / "sim.h5", n=12, first=100)
    config = build(QNetConfig, {"crop_size": 32, "batch_size": 4, "steps": 10, "extra_share": 0.25,
                                "val_fold": False, "keep_best": False, "workers": 0})  # fmt: skip
    selection = select([str(real)], "image-3fold-seed0/fold0", extra=[str(sim)], val_fold=False)
    trainer = Trainer(QNetTask(config, selection), torch.device("cpu"), Dist())
    sampler = trainer._loader().batch_sampler
    rows = trainer.train_set.rows
    drawn = [rows[k][0] for batch in sampler for k, _ in batch]  # the file of every drawn item
    assert len(drawn) == 40 and drawn.count(1) == 10  # a quarter from sim.h5 (file 1), though it holds 3/4


def test_a_detector_init_of_another_width_names_the_keys_that_size_it(tmp_path):
    from safetensors.torch import save_file

    from graspdata.errors import GraspDataError
    from train.initial import initialise
    from train.models.detector import build_detector

    small = {"returned_layers": (1,), "fpn_channels": 16, "mask_head_channels": 16, "box_head_width": 32,
             "anchor_sizes": ((32,), (64,))}  # fmt: skip
    save_file(build_detector("resnet18_fpn", **small).state_dict(), tmp_path / "w64.safetensors")
    narrow = build_detector("resnet18_fpn", backbone_width=16, **small)
    with pytest.raises(GraspDataError, match=r"\(64,\) != \(16,\).*backbone_width=0"):
        initialise(narrow, "detector", tmp_path / "w64.safetensors")


def test_an_init_with_another_opening_unit_is_one_line(tmp_path, tiny_file, capsys):
    first = train(tmp_path / "a", tiny_file, "qnet")  # opening_ref crop, the default
    capsys.readouterr()
    argv = ["qnet", "--preset", "demo-cpu", "--data", str(tiny_file), "--out", str(tmp_path / "q"), "--set",
            "steps=1", "workers=0", f"init={first}", "opening_ref=object", *SETS["qnet"]]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "init: trained with opening_ref=crop, this run has opening_ref=object" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "q").exists()


@pytest.mark.parametrize(
    "conventions, ours, refused",
    [({}, "object", True), ({}, "crop", False), ({"opening_ref": "object"}, "object", False)],
)
def test_a_bundle_from_before_opening_ref_counts_as_crop(tmp_path, conventions, ours, refused):
    entry = {"net": "qnet", "weights": "qnet.safetensors", "conventions": {"input": "depth", **conventions}}
    (tmp_path / "bundle.json").write_text(json.dumps({"networks": {"qnet": entry}}))
    config = SimpleNamespace(opening_ref=ours)
    if refused:
        with pytest.raises(GraspDataError, match="opening_ref=crop"):
            check_matches("qnet", tmp_path, config)
    else:
        check_matches("qnet", tmp_path, config)
    check_matches("qnet", tmp_path / "weights.safetensors", config)  # a bare weights file records nothing


@pytest.mark.parametrize(
    "conventions, ours, refused",
    [
        ({"input": "rgbd"}, {"input": "height", "mask_head": "standard"}, "input=rgbd"),
        (
            {"input": "rgbd"},
            {"input": "rgbd", "mask_head": "occluder"},
            "mask_head=standard",
        ),  # from before it
        ({"input": "rgbd", "mask_head": "occluder"}, {"input": "rgbd", "mask_head": "occluder"}, ""),
    ],
)
def test_a_detector_init_must_share_its_input_and_mask_head(tmp_path, conventions, ours, refused):
    entry = {"net": "detector", "weights": "detector.safetensors", "conventions": conventions}
    (tmp_path / "bundle.json").write_text(json.dumps({"networks": {"detector": entry}}))
    if refused:
        with pytest.raises(GraspDataError, match=f"init: trained with {refused}"):
            check_matches("detector", tmp_path, SimpleNamespace(**ours))
    else:
        check_matches("detector", tmp_path, SimpleNamespace(**ours))
