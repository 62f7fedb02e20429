"""The training section's validation figures are labelled as selection figures, and each run names the rect runs of
the same report that score its weights, marking a part that is not held out from its training."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from evaluate.cli import main as eval_main
from evaluate.report import headline, plot, training
from evaluate.report.runs import load_runs
from tests.evaluate.tinybundles import SPLIT

SELECTION = "selection (validation set that chose the checkpoint)"
SCORED = "the same weights scored in this report (a test part unless marked)"


@pytest.fixture(scope="module")
def rects(tiny, tmp_path_factory) -> dict[str, Path]:
    """The tiny cascade's rect runs on the test part of the tiny file and on its training part."""
    root = tmp_path_factory.mktemp("report-training")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for part in ("test", "train"):
            argv = ["rect", "--model", str(tiny.bundle), "--data", str(tiny.data), "--split", f"{SPLIT}/{part}",
                    "--detector", "oracle", "--quiet", "-o", str(root / part)]  # fmt: skip
            assert eval_main(argv) == 0
    finally:
        torch.set_num_threads(before)
    return {part: root / part for part in ("test", "train")}


def _cells(lines: list[str], name: str) -> list[str]:
    """The cells of the table row that starts with `name`."""
    (line,) = [x for x in lines if x.startswith(f"| {name} |")]
    return [c.strip() for c in line.strip("|").split(" | ")]


def test_the_column_and_the_headline_say_selection_and_name_the_test_score(tiny, rects, tmp_path):
    runs = load_runs([*tiny.runs.values(), rects["test"]])
    lines = training.section([r for r in runs if r.kind == "training"], plot.Figures(tmp_path), runs)
    head = _cells(lines, "run")
    assert SELECTION in head and "best (validation)" not in head
    score = json.loads((rects["test"] / "score.json").read_text())
    networks = json.loads((tiny.bundle / "bundle.json").read_text())["networks"]
    column = head.index(SCORED)
    for net in ("detector", "ynet", "qnet"):
        cell = _cells(lines, net)[column]
        assert cell.startswith(f"rect run test (tiny.h5, {SPLIT}/test, exact IoU, top-1): cascade")
        assert f"({score['correct']}/{score['scored']})" in cell
        assert cell.endswith(f"with its best checkpoint, step {networks[net]['step']}")  # no mark: held out
    assert _cells(lines, "grconvnet")[column] == "none in this report"  # the rect run scored the cascade only
    (line,) = [x for x in headline(runs).splitlines() if x.startswith("- Training")]
    assert line.startswith(f"- Training, {SELECTION}") and "[scored: rect run test" in line


def test_a_score_on_the_samples_that_trained_the_network_is_marked(tiny, rects, tmp_path):
    runs = load_runs([tiny.runs["qnet"], rects["train"]])
    lines = training.section([runs[0]], plot.Figures(tmp_path), runs)
    cell = _cells(lines, "qnet")[_cells(lines, "run").index(SCORED)]
    assert cell.startswith("rect run train (")
    assert cell.endswith("(NOT a test part: some of these samples trained or validated it)")


@pytest.mark.parametrize("part, mark", [("test", ""), ("val", " (NOT a test part")])
def test_a_score_run_gives_each_network_its_own_metric_on_the_part_marked_unless_held_out(
    tiny, tmp_path, part, mark
):
    from train.cli import main as train_main

    out = tmp_path / f"score-{part}.json"
    argv = ["score", "--model", str(tiny.bundle), "--net", "ynet,qnet", "--data", str(tiny.data), "--split",
            f"{SPLIT}/{part}", "-o", str(out)]  # fmt: skip
    assert train_main(argv) == 0
    record = json.loads(out.read_text())
    runs = load_runs([tiny.runs["ynet"], tiny.runs["qnet"], tiny.runs["detector"], out])
    lines = training.section([r for r in runs if r.kind == "training"], plot.Figures(tmp_path), runs)
    column = _cells(lines, "run").index(SCORED)
    for net, metric in (("ynet", "angle within 30 deg"), ("qnet", "Q-Net's point on a positive")):
        scored = record["networks"][net]
        cell = _cells(lines, net)[column]
        value = training.value(
            scored["selection"]["metric"], scored["metrics"][scored["selection"]["metric"]]
        )
        start = f"score run score-{part} (tiny.h5, {SPLIT}/{part}): {net} {metric} {value} of {scored['items']} items"
        assert cell.startswith(start), cell
        assert (mark in cell) if mark else cell.endswith(f"step {scored['selection']['step']}"), cell
    assert _cells(lines, "detector")[column] == "none in this report"  # only the networks it scored


def test_a_score_over_two_files_is_marked_when_only_the_second_was_seen(tiny, tmp_path):
    from train.cli import main as train_main

    copy = tmp_path / "copy.h5"
    shutil.copy(tiny.data, copy)  # the same samples under another path: none of them trained the run
    out = tmp_path / "score.json"
    argv = ["score", "--model", str(tiny.bundle), "--net", "qnet", "--data", str(copy), str(tiny.data),
            "--split", f"{SPLIT}/val", "-o", str(out)]  # fmt: skip
    assert train_main(argv) == 0
    runs = load_runs([tiny.runs["qnet"], out])
    lines = training.section([runs[0]], plot.Figures(tmp_path), runs)
    cell = _cells(lines, "qnet")[_cells(lines, "run").index(SCORED)]
    assert cell.startswith(f"score run score (copy.h5, tiny.h5, {SPLIT}/val): qnet ")
    assert cell.endswith("(NOT a test part: some of these samples trained or validated it)")


def test_a_run_that_ended_with_a_warning_says_so_in_its_row(tiny, tmp_path):
    (run,) = load_runs([tiny.runs["grconvnet"]])
    assert "warning" not in training.caveat(run)
    run.summary["warning"] = "its quality map barely depends on its input"
    (row,) = [x for x in training.section([run], plot.Figures(tmp_path)) if x.startswith("| grconvnet |")]
    assert "(warning: its quality map barely depends on its input)" in row
    for key in ("val_fold", "keep_best"):  # a crossval fold run, a run that kept no best checkpoint
        run.record["config"] = {key: False}
        assert training.caveat(run).startswith(f" ({key}=false: ")
        assert training.caveat(run).endswith(") (warning: its quality map barely depends on its input)")
