"""The training loop: reproducible byte for byte, exact resume, Ctrl-C, non-finite losses, bad checkpoints."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal

import pytest
import torch
import yaml
from safetensors.torch import load_file

from graspdata.errors import GraspDataError
from graspdata.splits import SplitSpec, add_splits
from train import checkpoint
from train.bundle import write_bundle
from train.cli import main
from train.engine import Trainer
from train.tasks.ynet import YNetTask

SMALL = ["fc_width=32", "crop_size=32", "batch_size=8", "log_every=2", "val_every=4", "checkpoint_every=4"]


def ynet(tmp_path, data, name, *extra):
    out = tmp_path / name
    argv = ["ynet", "--data", str(data), "--out", str(out), "--set", "steps=12", *SMALL, *extra]
    return main(argv), out


def rows(run):
    with (run / "metrics.csv").open() as f:
        return list(csv.reader(f))


def ctrl_c_at(monkeypatch, at: int, signals: tuple[str, ...] = ("SIGINT",)) -> list[int]:
    """Y-Net's loss made to send `signals` to this process at its `at`-th call; the calls it counts."""
    real = YNetTask.loss
    calls: list[int] = []

    def interrupt(self, model, batch, device):
        calls.append(1)
        if len(calls) == at:
            for name in signals:
                os.kill(os.getpid(), getattr(signal, name))
        return real(self, model, batch, device)

    monkeypatch.setattr(YNetTask, "loss", interrupt)
    return calls


def test_the_same_config_and_seed_give_the_same_metrics_byte_for_byte(tmp_path, tiny_file):
    code_a, a = ynet(tmp_path, tiny_file, "a", "workers=2")
    code_b, b = ynet(tmp_path, tiny_file, "b", "workers=2")
    assert code_a == code_b == 0
    assert (a / "metrics.csv").read_bytes() == (b / "metrics.csv").read_bytes()
    assert len(rows(a)) == 1 + 6 + 3  # header, 6 train rows, 3 validations
    _, c = ynet(tmp_path, tiny_file, "c", "workers=0", "seed=1")
    assert (c / "metrics.csv").read_bytes() != (a / "metrics.csv").read_bytes()


def test_bfloat16_on_the_cpu_is_reproducible_and_changes_the_numbers(tmp_path, tiny_file):
    fast = ("workers=0", "cpu_amp=true", "channels_last=true")
    (_, a), (_, b) = ynet(tmp_path, tiny_file, "a", *fast), ynet(tmp_path, tiny_file, "b", *fast)
    _, plain = ynet(tmp_path, tiny_file, "plain", "workers=0")
    assert (a / "metrics.csv").read_bytes() == (b / "metrics.csv").read_bytes()
    assert rows(a)[1][4] != rows(plain)[1][4]  # the first loss, computed in bfloat16


def test_the_run_directory_holds_config_env_metrics_timings_and_checkpoints(tmp_path, tiny_file):
    _, run = ynet(tmp_path, tiny_file, "run", "workers=0")
    for name in ("config.yaml", "env.json", "metrics.csv", "timings.csv", "summary.json"):
        assert (run / name).is_file(), name
    saved = checkpoint.load(run / "checkpoints" / "last.pt")
    assert saved["step"] == 12 and {"model", "optimizer", "scheduler", "scaler", "rng", "state"} <= set(saved)
    assert (run / "checkpoints" / "previous.pt").is_file() and (run / "checkpoints" / "best.pt").is_file()
    assert "elapsed_s" not in (run / "metrics.csv").read_text()


@pytest.mark.parametrize("crash_at", [8, 10])
def test_a_run_killed_and_resumed_gives_the_uninterrupted_rows(tmp_path, tiny_file, monkeypatch, crash_at):
    _, whole = ynet(tmp_path, tiny_file, "whole", "workers=2")
    real = Trainer._step

    def crash(self, batch):
        if self.state.step == crash_at:
            raise SystemError("killed")
        return real(self, batch)

    monkeypatch.setattr(Trainer, "_step", crash)
    with pytest.raises(SystemError):
        ynet(tmp_path, tiny_file, "part", "workers=2")
    monkeypatch.setattr(Trainer, "_step", real)
    part = tmp_path / "part"
    assert main(["ynet", "--resume", str(part)]) == 0
    assert (part / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()


@pytest.mark.parametrize(
    "signals", [("SIGINT",), ("SIGUSR1",), ("SIGINT", "SIGUSR1")], ids=["terminal", "relayed", "both"]
)
def test_ctrl_c_checkpoints_and_the_resumed_run_loses_nothing(tmp_path, tiny_file, monkeypatch, signals):
    """The terminal's Ctrl-C, a parent's relay of it (graspdata.interrupts), or both: the run ends its step."""
    _, whole = ynet(tmp_path, tiny_file, "whole", "workers=0")
    real = YNetTask.loss
    ctrl_c_at(monkeypatch, 6, signals)
    code, part = ynet(tmp_path, tiny_file, "part", "workers=0")
    assert code == 130
    assert checkpoint.load(part / "checkpoints" / "last.pt")["step"] == 6
    monkeypatch.setattr(YNetTask, "loss", real)
    assert main(["ynet", "--resume", str(part)]) == 0
    assert (part / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()


@pytest.mark.parametrize("at", [8, 12], ids=["validation due", "last step"])
def test_a_ctrl_c_before_a_due_validation_checkpoints_first_and_the_resumed_run_validates(
    tmp_path, tiny_file, monkeypatch, at
):
    """The checkpoint must come within a parent's grace, so the validation due at that step waits for the
    resumed run, which does it first: its rows, best checkpoint and summary are the uninterrupted run's."""
    _, whole = ynet(tmp_path, tiny_file, "whole", "workers=0")
    real_loss, real_validate = YNetTask.loss, YNetTask.validate
    validated = []

    def validate(self, *args):
        validated.append(1)
        return real_validate(self, *args)

    ctrl_c_at(monkeypatch, at)
    monkeypatch.setattr(YNetTask, "validate", validate)
    code, part = ynet(tmp_path, tiny_file, "part", "workers=0")
    assert code == 130 and len(validated) == at // 4 - 1  # the validations before `at`, not the one due at it
    saved = checkpoint.load(part / "checkpoints" / "last.pt")
    assert saved["step"] == at and saved["state"]["val_pending"]
    assert json.loads((part / "summary.json").read_text())["val_pending"]  # not finished (evaluate.crossval)
    monkeypatch.setattr(YNetTask, "loss", real_loss)
    assert main(["ynet", "--resume", str(part)]) == 0
    assert (part / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()
    summary = {run: json.loads((run / "summary.json").read_text()) for run in (part, whole)}
    assert {k: v for k, v in summary[part].items() if k != "data"} == {
        k: v for k, v in summary[whole].items() if k != "data"
    }
    best = {run: checkpoint.load(run / "checkpoints" / "best.pt") for run in (part, whole)}
    assert best[part]["step"] == best[whole]["step"]
    for name, tensor in best[whole]["model"].items():
        assert torch.equal(best[part]["model"][name], tensor), name
    assert not checkpoint.load(part / "checkpoints" / "last.pt")["state"]["val_pending"]


def test_early_stopping_after_the_resumed_validation_stops_where_the_uninterrupted_run_does(
    tmp_path, tiny_file, monkeypatch
):
    """No better validation after step 4 and early_stop=1: the uninterrupted run stops at step 8; interrupted at
    8, the resumed run validates, stops there too and trains no further step."""
    real_validate = YNetTask.validate

    def flat(self, *args):
        return {**real_validate(self, *args), "acc_30": 0.5}  # never better than the first

    monkeypatch.setattr(YNetTask, "validate", flat)
    code, whole = ynet(tmp_path, tiny_file, "whole", "workers=0", "early_stop=1")
    assert code == 0 and json.loads((whole / "summary.json").read_text())["step"] == 8
    calls = ctrl_c_at(monkeypatch, 8)
    assert ynet(tmp_path, tiny_file, "part", "workers=0", "early_stop=1")[0] == 130
    part = tmp_path / "part"
    assert main(["ynet", "--resume", str(part)]) == 0
    assert len(calls) == 8  # not one step after the resume
    assert (part / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()
    assert checkpoint.load(part / "checkpoints" / "last.pt")["state"]["stale"] == 1


def test_a_crash_during_the_resumed_validation_leaves_no_second_row_and_bundling_waits_for_it(
    tmp_path, tiny_file, monkeypatch
):
    """The resumed run writes the pending validation's row, then dies before its checkpoint: the next resume
    validates again without keeping the first row. Until then the run is not bundled."""
    _, whole = ynet(tmp_path, tiny_file, "whole", "workers=0")
    real_loss, real_save = YNetTask.loss, Trainer._save
    ctrl_c_at(monkeypatch, 8)
    assert ynet(tmp_path, tiny_file, "part", "workers=0")[0] == 130
    monkeypatch.setattr(YNetTask, "loss", real_loss)
    part = tmp_path / "part"

    def crash(self):
        raise SystemError("killed")

    monkeypatch.setattr(Trainer, "_save", crash)
    with pytest.raises(SystemError):
        main(["ynet", "--resume", str(part)])
    assert any(r[0] == "8" and r[2] == "val" for r in rows(part)[1:])  # written before the crash
    summary = json.loads((part / "summary.json").read_text())
    (part / "summary.json").write_text(
        json.dumps({**summary, "val_pending": False})
    )  # an older summary's word
    with pytest.raises(GraspDataError, match="stopped before its validation at step 8; resume it"):
        write_bundle({"ynet": part}, tmp_path / "bundle", "cascade")  # the checkpoint's state decides
    assert not (tmp_path / "bundle").exists()
    monkeypatch.setattr(Trainer, "_save", real_save)
    assert main(["ynet", "--resume", str(part)]) == 0
    assert (part / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()


def test_a_non_finite_loss_stops_naming_the_step_and_keeps_the_last_checkpoint(
    tmp_path, tiny_file, monkeypatch, capsys
):
    real = YNetTask.loss
    calls = []

    def explode(self, model, batch, device):
        loss, values = real(self, model, batch, device)
        calls.append(1)
        return (loss * float("nan") if len(calls) == 6 else loss), values

    monkeypatch.setattr(YNetTask, "loss", explode)
    code, run = ynet(tmp_path, tiny_file, "run", "workers=0")
    err = capsys.readouterr().err
    assert code == 1 and "step 6: the loss is not finite" in err and "Traceback" not in err
    assert checkpoint.load(run / "checkpoints" / "last.pt")["step"] == 4


def test_a_corrupt_checkpoint_is_one_line_and_the_previous_one_is_intact(tmp_path, tiny_file, capsys):
    _, run = ynet(tmp_path, tiny_file, "run", "workers=0")
    (run / "checkpoints" / "last.pt").write_bytes(b"not a checkpoint")
    capsys.readouterr()
    assert main(["ynet", "--resume", str(run), "--set", "steps=16"]) == 2
    err = capsys.readouterr().err
    assert "corrupt checkpoint" in err and "previous.pt" in err and err.count("\n") == 1
    assert checkpoint.load(run / "checkpoints" / "previous.pt")["step"] == 8


def test_resume_refuses_keys_that_change_the_run(tmp_path, tiny_file, capsys):
    _, run = ynet(tmp_path, tiny_file, "run", "workers=0")
    capsys.readouterr()
    assert main(["ynet", "--resume", str(run), "--set", "lr=0.5"]) == 2
    assert "cannot change on --resume" in capsys.readouterr().err
    assert main(["ynet", "--resume", str(run), "--set", "steps=14"]) == 0
    assert checkpoint.load(run / "checkpoints" / "last.pt")["step"] == 14


def test_an_existing_run_directory_is_not_overwritten(tmp_path, tiny_file, capsys):
    _, run = ynet(tmp_path, tiny_file, "run", "workers=0")
    before = (run / "metrics.csv").read_bytes()
    capsys.readouterr()
    code, _ = ynet(tmp_path, tiny_file, "run", "workers=0")
    assert code == 2 and "--resume" in capsys.readouterr().err
    assert (run / "metrics.csv").read_bytes() == before


def test_the_loss_falls_on_a_learnable_toy(tmp_path, bars_file):
    out = tmp_path / "toy"
    argv = ["ynet", "--data", str(bars_file), "--out", str(out), "--set", "steps=60", "fc_width=64",
            "crop_size=32", "crop_scale=grasp", "crop_margin=2.5", "label_sigma=4", "batch_size=16",
            "log_every=10", "val_every=60", "workers=0", "lr=0.002"]  # fmt: skip
    assert main(argv) == 0
    losses = [float(r[4]) for r in rows(out)[1:] if r[2] == "train"]
    assert losses[-1] < losses[0] - 0.3, losses


def test_resume_refuses_new_steps_that_would_change_a_cosine_schedule(tmp_path, tiny_file, capsys):
    _, run = ynet(tmp_path, tiny_file, "run", "workers=0", "scheduler=cosine")
    capsys.readouterr()
    assert main(["ynet", "--resume", str(run), "--set", "steps=16"]) == 2
    err = capsys.readouterr().err
    assert "steps=16 would change the learning rates of the 12 steps done" in err and err.count("\n") == 1
    assert checkpoint.load(run / "checkpoints" / "last.pt")["step"] == 12
    assert main(["ynet", "--resume", str(run), "--set", "steps=10"]) == 2
    assert "already at step 12" in capsys.readouterr().err


@pytest.mark.parametrize("schedule", [["scheduler=constant"], ["scheduler=cosine", "warmup_steps=12"]])
def test_resuming_with_more_steps_equals_a_run_started_with_them(tmp_path, tiny_file, schedule):
    """Allowed where the steps done keep their learning rates: then the resumed run is the longer run."""
    _, short = ynet(tmp_path, tiny_file, "short", "workers=0", *schedule)
    assert main(["ynet", "--resume", str(short), "--set", "steps=16"]) == 0
    _, long = ynet(tmp_path, tiny_file, "long", "workers=0", *schedule, "steps=16")
    assert (short / "metrics.csv").read_bytes() == (long / "metrics.csv").read_bytes()


def _detector(tmp_path, data, name, *extra):
    out = tmp_path / name
    argv = ["detector", "--preset", "demo-cpu", "--data", str(data), "--out", str(out), "--set", "steps=2",
            "workers=0", "log_every=1", "checkpoint_every=0", "image_size=[48,64]", "batch_size=2", "val_limit=2", *extra]  # fmt: skip
    assert main(argv) == 0
    return {(r[0], r[2]): r for r in rows(out)[1:]}


def test_the_detectors_rows_at_a_step_do_not_depend_on_val_every(tmp_path, tiny_file):
    """Mask R-CNN's box sampling reads the global torch RNG; a validation in between must not move it."""
    often = _detector(tmp_path, tiny_file, "often", "val_every=1")
    once = _detector(tmp_path, tiny_file, "once", "val_every=2")
    assert ("1", "val") in often and ("1", "val") not in once
    assert often[("2", "train")] == once[("2", "train")]
    assert often[("2", "val")] == once[("2", "val")]


def test_validation_leaves_the_global_rng_alone(tmp_path, tiny_file, monkeypatch):
    states = []
    real = Trainer.validate

    def validate(self):
        before = torch.get_rng_state()
        values = real(self)
        states.append(torch.equal(before, torch.get_rng_state()))
        return values

    monkeypatch.setattr(Trainer, "validate", validate)
    ynet(tmp_path, tiny_file, "run", "workers=2")
    assert states == [True, True, True]


def test_resume_refuses_data_files_other_than_the_runs_own(tmp_path, tiny_file, capsys):
    data = tmp_path / "data.h5"
    shutil.copy(tiny_file, data)
    _, run = ynet(tmp_path, data, "run", "workers=0", "split=image-50-25-25-seed0")
    (recorded,) = yaml.safe_load((run / "config.yaml").read_text())["data_files"]
    assert recorded["path"] == str(data) and recorded["size"] == data.stat().st_size
    assert len(recorded["content_id"]) == 64
    add_splits(data, [SplitSpec(kind="image", fractions=(0.8, 0.1, 0.1), seed=1)])  # changed in place
    capsys.readouterr()
    assert main(["ynet", "--resume", str(run), "--set", "steps=14"]) == 2
    err = capsys.readouterr().err
    assert f"error: {data}: not the data this run started with" in err and err.count("\n") == 1
    assert checkpoint.load(run / "checkpoints" / "last.pt")["step"] == 12


def test_resume_refuses_another_number_of_data_files():
    from train.launch import _check_files

    one = {"path": "a.h5", "size": 1, "content_id": "0" * 64}
    _check_files([one], [dict(one)])
    with pytest.raises(GraspDataError, match="started on 1 data files, resumed on 2"):
        _check_files([one], [dict(one), {**one, "path": "b.h5"}])


@pytest.mark.parametrize("which", ["best", "last"])
def test_a_bundle_reads_each_checkpoint_once_and_holds_the_chosen_weights(
    tmp_path, tiny_file, monkeypatch, which
):
    real_validate, calls = YNetTask.validate, []

    def worse(self, *args):  # each validation worse than the last: best.pt is step 4's, last.pt 12's
        calls.append(1)
        return {**real_validate(self, *args), "acc_30": 1 / len(calls)}

    monkeypatch.setattr(YNetTask, "validate", worse)
    code, run = ynet(tmp_path, tiny_file, "run", "workers=0")
    assert checkpoint.load(run / "checkpoints" / "best.pt")["step"] == 4
    assert code == 0
    read = []
    real_load = checkpoint.load

    def counted(path, *args, **kwargs):
        read.append(path.name)
        return real_load(path, *args, **kwargs)

    monkeypatch.setattr(checkpoint, "load", counted)
    write_bundle({"ynet": run}, tmp_path / "bundle", "cascade", which)
    assert sorted(read) == sorted({"last.pt", f"{which}.pt"})  # last.pt's state is checked in either case
    index = json.loads((tmp_path / "bundle" / "bundle.json").read_text())
    saved = real_load(run / "checkpoints" / f"{which}.pt")
    assert (
        index["networks"]["ynet"]["checkpoint"] == which
        and index["networks"]["ynet"]["step"] == saved["step"]
    )
    weights = load_file(tmp_path / "bundle" / "ynet.safetensors")  # the chosen checkpoint's weights
    assert weights.keys() == saved["model"].keys()
    assert all(torch.equal(weights[k], saved["model"][k]) for k in weights)
