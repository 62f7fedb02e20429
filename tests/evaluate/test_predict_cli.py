"""`grasp-eval predict` and `rect` through evaluate.cli.main: the predictions file's layout (docs/FORMAT.md),
peers scored the same way, and bad input: exit 2, one line naming the path, nothing at the output path."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from evaluate.cli import main
from evaluate.predictions import read_predictions
from graspdata.format import GraspFile
from tests.evaluate.tinybundles import SPLIT, part_ids
from tests.factories import make_file

pytestmark = pytest.mark.usefixtures("one_thread")

TEST = f"{SPLIT}/test"


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_predict_writes_the_documented_layout(tiny, tmp_path, capsys):
    out = tmp_path / "pred.h5"
    argv = ["predict", "--model", tiny.bundle, "--data", tiny.data, "--split", TEST, "--top", "3",
            "--detector", "oracle", "--quiet", "-o", out]  # fmt: skip
    code, printed, _ = _run(capsys, *argv)
    assert code == 0 and f"wrote {out}" in printed
    ids = part_ids(tiny.data)
    with h5py.File(out, "r") as f:
        assert f.attrs["format"] == "grasp-predictions" and int(f.attrs["format_version"]) == 1
        assert f.attrs["model"] == str(tiny.bundle) and f.attrs["data"] == str(tiny.data)
        assert f.attrs["split"] == TEST
        options = json.loads(f.attrs["options"])
        assert options["top"] == 3 and options["detector"] == "oracle" and options["point"] == "qnet"
        g = f["predictions"]
        assert sorted(g) == ["offsets", "params", "sample_id", "score"]
        assert [s.decode() if isinstance(s, bytes) else s for s in g["sample_id"][:]] == ids
        offsets = g["offsets"][:]
        assert offsets.tolist() == list(range(len(ids) + 1))  # the oracle: one object, one grasp each
        assert g["params"].shape == (offsets[-1], 5) and g["score"].shape == (offsets[-1],)
    pred = read_predictions(out)  # the reader checks every rule of the layout
    assert pred.sample_id == ids and (pred.params[:, 2] >= 0).all() and (pred.params[:, 2] < np.pi).all()


def test_top_k_caps_the_grasps_per_sample_and_ranks_them(tiny, tmp_path, capsys):
    out = tmp_path / "pred.h5"
    argv = ["predict", "--model", tiny.peer, "--data", tiny.data, "--top", "2", "--quiet", "-o", out]
    assert _run(capsys, *argv)[0] == 0
    pred = read_predictions(out)
    with GraspFile(tiny.data) as f:
        assert pred.sample_id == f.ids and pred.attrs["split"] == ""  # no --split: every sample
    assert (pred.counts <= 2).all()
    for i in range(len(pred)):
        _, scores = pred.grasps(i)
        assert (np.diff(scores) <= 0).all()


def test_rect_scores_a_cascade_and_a_peer_the_same_way(tiny, tmp_path, capsys):
    scores = {}
    for name, bundle, extra in (("cascade", tiny.bundle, ["--detector", "oracle"]), ("peer", tiny.peer, [])):
        run = tmp_path / name
        argv = ["rect", "--model", bundle, "--data", tiny.data, "--split", TEST, *extra, "--quiet", "-o", run]
        code, printed, _ = _run(capsys, *argv)
        assert code == 0 and "overall" in printed
        assert sorted(p.name for p in run.iterdir()) == ["predictions.h5", "score.json"]
        scores[name] = json.loads((run / "score.json").read_text())
        pred = read_predictions(run / "predictions.h5")
        assert pred.attrs["model"] == str(bundle) and pred.sample_id == part_ids(tiny.data)
    cascade, peer = scores["cascade"], scores["peer"]
    assert set(cascade) == set(peer)
    for key in ("split", "scored", "samples", "top", "iou", "data"):
        assert cascade[key] == peer[key]
    assert cascade["scored"] == len(part_ids(tiny.data)) and cascade["split"] == TEST
    assert cascade["model"] == str(tiny.bundle) and peer["model"] == str(tiny.peer)


def test_rect_refuses_an_output_folder_that_holds_files(tiny, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("mine")
    code, _, err = _run(capsys, "rect", "--model", tiny.bundle, "--data", tiny.data, "--quiet", "-o", run)
    assert code == 2 and str(run) in err and len(err.strip().splitlines()) == 1
    assert [p.name for p in run.iterdir()] == ["notes.txt"]


def _break(bundle: Path, how: str, root: Path) -> tuple[Path, str]:
    """A broken copy of `bundle` and the path its error must name."""
    broken = root / f"bundle-{how}"
    shutil.copytree(bundle, broken)
    index = broken / "bundle.json"
    record = json.loads(index.read_text())
    if how == "no-weights":
        (broken / record["networks"]["qnet"]["weights"]).unlink()
        return broken, str(broken / record["networks"]["qnet"]["weights"])
    if how == "no-index":
        index.unlink()
        return broken, str(broken)
    if how == "no-network":
        del record["networks"]["qnet"]
    elif how == "version":
        record["version"] = 99
    elif how == "format":
        record["format"] = "some-other-format"
    index.write_text(json.dumps(record))
    return broken, str(index)


@pytest.mark.parametrize("command", ["predict", "rect"])
@pytest.mark.parametrize(
    "how, message",
    [
        ("no-weights", "weights"),
        ("no-index", "not a model bundle"),
        ("no-network", "lacks qnet"),
        ("version", "version 99 is not supported"),
        ("format", "not a model bundle"),
    ],
)
def test_a_broken_bundle_is_one_line_and_nothing_is_written(tiny, tmp_path, capsys, command, how, message):
    broken, named = _break(tiny.bundle, how, tmp_path)
    out = tmp_path / ("pred.h5" if command == "predict" else "run")
    code, _, err = _run(capsys, command, "--model", broken, "--data", tiny.data, "--quiet", "-o", out)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert named in lines[0] and message in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("command", ["predict", "rect"])
def test_a_split_the_data_file_lacks_is_one_line_and_nothing_is_written(tiny, tmp_path, capsys, command):
    out = tmp_path / ("pred.h5" if command == "predict" else "run")
    argv = ["--model", tiny.peer, "--data", tiny.data, "--split", "nosuch/test", "--quiet", "-o", out]
    code, _, err = _run(capsys, command, *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert str(tiny.data) in lines[0] and "no split 'nosuch/test'" in lines[0] and f"{SPLIT}/test" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("command", ["predict", "rect"])
def test_a_missing_data_file_is_one_line_and_nothing_is_written(tiny, tmp_path, capsys, command):
    out, absent = tmp_path / ("pred.h5" if command == "predict" else "run"), tmp_path / "absent.h5"
    code, _, err = _run(capsys, command, "--model", tiny.peer, "--data", absent, "--quiet", "-o", out)
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(absent) in err
    assert not out.exists()


def test_cascade_options_on_a_peer_are_refused(tiny, tmp_path, capsys):
    out = tmp_path / "pred.h5"
    argv = ["predict", "--model", tiny.peer, "--data", tiny.data, "--point", "centre", "--quiet", "-o", out]
    code, _, err = _run(capsys, *argv)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert str(tiny.peer) in err and "do not apply to a peer" in err
    assert not out.exists()


def test_another_image_size_is_warned_about_in_one_line_and_predicted(tiny, tmp_path, capsys):
    """docs/evaluate.md: the bundle runs on any size; predict warns when the file's size differs."""
    small = make_file(tmp_path / "small.h5", n=2, size=(64, 96), instance_mask_method="test")
    out = tmp_path / "pred.h5"
    argv = ["predict", "--model", tiny.bundle, "--data", small, "--detector", "oracle", "--quiet", "-o", out]
    code, _, err = _run(capsys, *argv)
    assert code == 0
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and str(small) in warnings[0]
    assert "64x96" in warnings[0] and "96x128" in warnings[0]
    pred = read_predictions(out)
    assert len(pred) == 2 and pred.counts.tolist() == [1, 1]
    assert (pred.params[:, 0] < 96).all() and (pred.params[:, 1] < 64).all()


def test_the_trained_size_gives_no_warning(tiny, tmp_path, capsys):
    argv = ["predict", "--model", tiny.peer, "--data", tiny.data, "--quiet", "-o", tmp_path / "pred.h5"]
    code, _, err = _run(capsys, *argv)
    assert code == 0 and "warning" not in err
