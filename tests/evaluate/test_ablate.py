"""`grasp-eval ablate`: one row per variant, peer and mask baseline on the same samples, in ablate.md, .csv
and .json; --variants; files without instance masks; an output folder holding files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from evaluate.ablate import COLUMNS, DEPTH_HEURISTIC, VARIANTS
from evaluate.baselines import MaskBaseline
from evaluate.cli import main
from evaluate.predict import FIELDS, folder_name
from evaluate.predictions import read_predictions
from evaluate.rectmetric import score
from evaluate.report.runs import load_run
from graspdata.format import GraspFile
from tests.evaluate.tinybundles import SPLIT, part_ids, patch_blob_detector
from tests.factories import make_file

pytestmark = pytest.mark.usefixtures("one_thread", "blob_detector")

BASELINES = ["random (true masks)", "heuristic (true masks)"]
NEED_MASKS = {"oracle detector", *BASELINES}


def _ablate(capsys, *argv) -> tuple[int, str, str]:
    code = main(["ablate", *(str(a) for a in argv), "--quiet"])
    out, err = capsys.readouterr()
    return code, out, err


def _rows(run: Path) -> list[dict]:
    return json.loads((run / "ablate.json").read_text())


@pytest.fixture(scope="module")
def full_run(tiny, tmp_path_factory) -> Path:
    """Every variant, the peer and the baselines on the test part of the tiny file."""
    run = tmp_path_factory.mktemp("ablate") / "run"
    argv = ["ablate", "--model", tiny.bundle, "--data", tiny.data, "--split", f"{SPLIT}/test",
            "--peer", tiny.peer, "--quiet", "-o", run]  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        patch_blob_detector(mp)
        assert main([str(a) for a in argv]) == 0
    return run


def _folder(run: Path, method: str) -> Path:
    """Where ablate keeps a row's predictions (RUN/<data stem>/<method slug>)."""
    return run / "tiny" / folder_name(method)


def test_every_variant_peer_and_baseline_is_one_row_on_the_same_samples(full_run, tiny):
    """Each row is its own predictions, scored on the test part: rescored here, exact and legacy IoU alike."""
    rows = _rows(full_run)
    assert [r["method"] for r in rows] == [*VARIANTS, "grconvnet", *BASELINES, DEPTH_HEURISTIC]
    assert {r["data"] for r in rows} == {"tiny.h5"}
    test = part_ids(tiny.data)  # the test part; all have positives
    with GraspFile(tiny.data) as f:
        for r in rows:
            pred = read_predictions(_folder(full_run, r["method"]) / "predictions.h5")
            assert pred.sample_id == test
            exact = score(pred, f, split=f"{SPLIT}/test")
            legacy = score(pred, f, split=f"{SPLIT}/test", iou="legacy")
            assert (r["correct"], r["accuracy"], [r["ci_low"], r["ci_high"]]) == (
                exact["correct"], exact["accuracy"], exact["ci"]
            )  # fmt: skip
            assert r["scored"] == len(test) and r["legacy_accuracy"] == legacy["accuracy"]
            assert r["ms_per_frame"] > 0


def test_the_heuristic_row_holds_the_heuristics_grasps(full_run, tiny):
    """The baseline run anew on each test sample gives the row's predictions, rank for rank."""
    pred = read_predictions(_folder(full_run, "heuristic (true masks)") / "predictions.h5")
    heuristic = MaskBaseline("heuristic")
    with GraspFile(tiny.data) as f:
        for i, sample_id in enumerate(pred.sample_id):
            grasps = heuristic(f.read(f.index_of(sample_id), FIELDS), 5)
            params, scores = pred.grasps(i)
            assert params == pytest.approx(np.stack([g.params for g in grasps]), abs=1e-5)
            assert scores.tolist() == pytest.approx([g.quality for g in grasps])


def test_the_csv_and_the_markdown_hold_the_same_rows(full_run):
    rows = _rows(full_run)
    with (full_run / "ablate.csv").open(newline="") as f:
        table = list(csv.DictReader(f))
    assert list(table[0]) == list(COLUMNS)
    assert [r["method"] for r in table] == [r["method"] for r in rows]
    assert [int(r["scored"]) for r in table] == [r["scored"] for r in rows]
    md = (full_run / "ablate.md").read_text().splitlines()
    body = [line for line in md if line.startswith("| tiny.h5 |")]
    assert [line.split(" | ")[1] for line in body] == [r["method"] for r in rows]
    assert "no instance masks" not in "\n".join(md)


def test_each_row_keeps_its_predictions_and_score(full_run, tiny):
    folders = sorted(p.parent.name for p in (full_run / "tiny").glob("*/predictions.h5"))
    assert len(folders) == len(VARIANTS) + 1 + len(BASELINES) + 1  # the variants, the peer, the baselines
    for folder in (full_run / "tiny").iterdir():
        pred = read_predictions(folder / "predictions.h5")
        assert pred.attrs["split"] == f"{SPLIT}/test" and pred.sample_id == part_ids(tiny.data)
        score = json.loads((folder / "score.json").read_text())
        assert score["scored"] == len(pred) and score["iou"] == "exact"
    oracle = read_predictions(full_run / "tiny" / "oracle-detector" / "predictions.h5")
    assert oracle.attrs["options"]["detector"] == "oracle" and oracle.attrs["model"] == str(tiny.bundle)
    peer = read_predictions(full_run / "tiny" / "grconvnet" / "predictions.h5")
    assert peer.attrs["model"] == str(tiny.peer) and peer.attrs["model_name"] == "grconvnet"


def test_variants_restrict_the_cascade_rows_and_a_note_says_what_the_figures_are(tiny, tmp_path, capsys):
    run = tmp_path / "run"
    argv = ["--model", tiny.bundle, "--data", tiny.data, "--split", f"{SPLIT}/test", "--variants", "cascade"]
    code, printed, _ = _ablate(capsys, *argv, "--note", "Development figures.", "-o", run)
    assert code == 0 and f"wrote {run}/ablate.md" in printed
    assert [r["method"] for r in _rows(run)] == ["cascade", *BASELINES, DEPTH_HEURISTIC]
    assert (run / "ablate.md").read_text().endswith("\n\nDevelopment figures.\n")
    assert load_run(run).note == "Development figures."  # the report prints it under the table


def test_a_file_without_instance_masks_has_no_mask_rows_and_a_note(tiny, tmp_path, capsys):
    maskless = make_file(tmp_path / "maskless.h5", n=3)  # instance_mask_method "none"
    run = tmp_path / "run"
    argv = ["--model", tiny.bundle, "--data", tiny.data, maskless]
    code, printed, _ = _ablate(capsys, *argv, "--variants", "cascade", "oracle detector", "-o", run)
    assert code == 0
    rows = _rows(run)
    by_file = {name: [r["method"] for r in rows if r["data"] == name] for name in ("tiny.h5", "maskless.h5")}
    assert by_file["tiny.h5"] == ["cascade", "oracle detector", *BASELINES, DEPTH_HEURISTIC]
    assert by_file["maskless.h5"] == ["cascade", DEPTH_HEURISTIC]  # the depth heuristic needs no masks
    assert not NEED_MASKS & set(by_file["maskless.h5"])
    assert [r["scored"] for r in rows if r["data"] == "maskless.h5"] == [3, 3]  # no --split: every sample
    notes = [line for line in (run / "ablate.md").read_text().splitlines() if "no instance masks" in line]
    assert len(notes) == 1 and notes[0].startswith("maskless.h5: ") and "tiny.h5" not in notes[0]
    assert "maskless.h5: no instance masks" in printed


def test_a_file_without_the_split_is_refused_in_one_line_before_any_work(tiny, tmp_path, capsys):
    other = make_file(tmp_path / "other.h5", n=3, instance_mask_method="test")  # no splits
    run = tmp_path / "run"
    argv = ["--model", tiny.bundle, "--data", tiny.data, other, "--split", f"{SPLIT}/test", "-o", run]
    code, _, err = _ablate(capsys, *argv)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert f"{other}: no split part {SPLIT}/test (the file has: none)" in err
    assert not run.exists()


def test_an_output_folder_holding_files_is_refused(tiny, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "keep.txt").write_text("mine")
    code, _, err = _ablate(capsys, "--model", tiny.bundle, "--data", tiny.data, "-o", run)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert str(run) in err and "already holds files" in err
    assert [p.name for p in run.iterdir()] == ["keep.txt"]


def test_a_compared_bundle_is_a_row_of_its_own(tiny, tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["ablate", "--model", str(tiny.bundle), "--data", str(tiny.data), "--split", f"{SPLIT}/test",
            "--variants", "cascade", "--compare", f"same bundle={tiny.bundle}", "-o", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    rows = {r["method"]: r for r in json.loads((out / "ablate.json").read_text())}
    assert rows["same bundle"]["correct"] == rows["cascade"]["correct"]  # the same weights: the same hits
    assert main([*argv[:-3], "--compare", "nameless", "-o", str(tmp_path / "x")]) == 2


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (lambda t: ["--peer", t.peer, "--peer", t.peer], "two rows would be named 'grconvnet'; name a peer"),
        (lambda t: ["--compare", f"cascade={t.bundle}"], "two rows would be named 'cascade'\n"),
        (lambda t: ["--compare", f"Centre point (no Q-Net)={t.bundle}"], "(and 'centre point (no Q-Net)')"),
        (lambda t: ["--compare", f"a={t.bundle}", "--compare", f"a={t.peer}"], "--compare a=... twice"),
        (
            lambda t: ["--compare", f"{DEPTH_HEURISTIC}={t.peer}"],
            f"two rows would be named {DEPTH_HEURISTIC!r}",
        ),
    ],
    ids=["two peers of one kind", "a variant's name", "a variant's folder", "one name twice", "a baseline's"],
)
def test_rows_that_would_share_a_name_or_a_folder_are_refused_in_one_line_before_any_work(
    tiny, tmp_path, capsys, extra, message
):
    run = tmp_path / "run"
    code, _, err = _ablate(capsys, "--model", tiny.bundle, "--data", tiny.data, *extra(tiny), "-o", run)
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err
    assert not run.exists()


def test_two_data_files_of_one_name_are_refused(tiny, tmp_path, capsys):
    other = tmp_path / "elsewhere" / Path(tiny.data).name
    other.parent.mkdir()
    other.write_bytes(Path(tiny.data).read_bytes())
    code, _, err = _ablate(capsys, "--model", tiny.bundle, "--data", tiny.data, other, "-o", tmp_path / "run")
    assert code == 2 and f"{other}: two data files named 'tiny'" in err
