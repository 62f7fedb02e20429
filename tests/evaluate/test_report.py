"""grasp-eval report: real tiny runs of every kind in, report.md with their numbers and valid PNGs out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from evaluate.cli import main as eval_main
from evaluate.report import fmt, headline, picks, qmaps, write_report, ynetbins
from evaluate.report.options import Options
from evaluate.report.runs import load_run
from tests.evaluate.tinybundles import NETS, SPLIT, make_tiny
from train.data.reader import crop_matrix

FAST = Options(samples=1, ynet_grasps=3, progress=False)


def _sim(root: Path) -> Path:
    """A sim run directory in the layout grasp-eval sim writes (run.json, summary.json {results, scenes, run})."""
    entry = {"successes": 7, "attempts": 10, "rate": 0.7, "ci": [0.397, 0.892], "seconds": 1.0,
             "reasons": {"nothing_grasped": 1, "slipped": 1, "collision": 1, "no_grasp_found": 0, "wrong_object": 0}}  # fmt: skip
    results = {
        "single": {"cascade": entry, "heuristic": {**entry, "successes": 4, "rate": 0.4}},
        "multiple": {"cascade": {**entry, "successes": 6, "rate": 0.6}, "heuristic": {**entry, "rate": 0.5}},
        "cluttered": {
            "cascade": {**entry, "cleared": 0.55},
            "heuristic": {**entry, "rate": 0.3, "cleared": 0.25},
        },
    }
    run = {"format": "graspkit-sim-eval", "version": 1, "seed": 3, "methods": ["cascade", "heuristic"]}
    folder = root / "sim"
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps(run))
    scenes = {k: {"scenes": 10, "objects": 1.0} for k in results}
    (folder / "summary.json").write_text(json.dumps({"results": results, "scenes": scenes, "run": run}))
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A tiny file, three trained networks, their bundle, a rect run, an ablation, speed and sim results."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("report-runs")
    tiny = make_tiny(root)
    data, bundle, peer, trained = tiny.data, tiny.bundle, tiny.peer, tiny.runs
    common = ["--model", str(bundle), "--data", str(data), "--split", f"{SPLIT}/test", "--quiet"]
    assert eval_main(["rect", *common, "--detector", "oracle", "-o", str(root / "rect")]) == 0
    peer_rect = ["rect", *common[2:], "--model", str(peer), "-o", str(root / "rect-peer")]
    assert eval_main(peer_rect) == 0
    assert eval_main(["ablate", *common, "--variants", "cascade", "-o", str(root / "abl")]) == 0
    speed = ["speed", "--model", str(bundle), "--data", str(data), "--images", "1", "--repeats", "1",
             "--warmup", "0", "--no-sampling", "-o", str(root / "speed.json")]  # fmt: skip
    assert eval_main(speed) == 0
    torch.set_num_threads(before)
    return {
        **trained,
        "rect": root / "rect",
        "rect-peer": root / "rect-peer",
        "abl": root / "abl",
        "speed": root / "speed.json",
        "sim": _sim(root),
    }


def _load(path: Path):
    return json.loads(path.read_text())


@pytest.mark.slow
def test_the_report_holds_every_runs_numbers_and_valid_small_figures(tmp_path, runs):
    out = tmp_path / "report"
    path = write_report(list(runs.values()), out, FAST)
    text = path.read_text()
    assert path == out / "report.md"
    score = _load(runs["rect"] / "score.json")
    assert fmt.rate(score["accuracy"], score["ci"], score["correct"], score["scored"]) in text
    for net in NETS:
        summary = _load(runs[net] / "summary.json")
        assert f"at step {summary['best_step']}" in text and net in text
    for row in _load(runs["abl"] / "ablate.json"):
        assert (
            f"| {row['method']} | {row['correct']} / {row['scored']} | {fmt.pct(row['accuracy'])} |" in text
        )
    cascade = _load(runs["speed"])["models"]["cascade"]
    assert f"| cascade | {fmt.ms(cascade['total']['median_ms'])} (" in text
    assert "70.0% [39.7-89.2%] (7/10), 55.0% cleared" in text  # Table III cell of the sim run
    # the headline's same-scene baseline: the mean of single and multiple, clutter's per-attempt rate beside it
    assert (
        "mask heuristic on the true mask 40 / 50% (mean 45.0%), cluttered 30% per attempt (25.0% cleared)"
        in text
    )
    figures = sorted((out / "figures").glob("*.png"))
    linked = {line.split("](")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")}
    assert linked == {f"figures/{p.name}" for p in figures}
    names = {p.stem for p in figures}
    assert {
        "rect-rect-best",
        "rect-rect-worst",
        "rect-rect-ynet-bins",
        "ablate-abl",
        "speed-speed",
        "sim-sim",
    } <= names
    assert {f"training-{net}" for net in NETS} <= names
    for png in figures:
        with Image.open(png) as image:
            image.verify()
        assert png.stat().st_size < 400_000
    widths = {p.stem: Image.open(p).size[0] for p in figures}
    assert widths["rect-rect-best"] == 900 and widths["rect-rect-peer-best"] == 600  # heat maps: cascade only
    assert "rect-rect-peer-ynet-bins" not in names
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.slow
def test_the_headline_gives_each_kind_its_result_and_baselines(runs):
    lines = headline(list(runs.values())).splitlines()
    starts = ["- Success in simulation", "- Rectangle metric", "- Ablations", "- Speed", "- Training"]
    kinds = [next(s for s in starts if line.startswith(s)) for line in lines]
    assert list(dict.fromkeys(kinds)) == starts and kinds.count("- Rectangle metric") == 2  # cascade, peer
    for rect in (line for line in lines if line.startswith("- Rectangle metric")):
        assert "against random grasp on the true mask" in rect and "mask heuristic on the true mask" in rect
    training = lines[-1]
    assert "Q-Net's point on a positive" in training and "crop centre" in training


@pytest.mark.slow
def test_the_cli_prints_the_headline_and_replaces_an_earlier_report(tmp_path, runs, capsys):
    out = tmp_path / "rep"
    argv = ["report", str(runs["speed"]), str(runs["sim"]), "-o", str(out), "--quiet"]
    assert eval_main(argv) == 0
    printed = capsys.readouterr().out
    assert "- Speed (cpu" in printed and f"wrote {out / 'report.md'}" in printed
    (out / "figures" / "stale.png").write_bytes(b"old")
    assert eval_main(argv) == 0
    assert not (out / "figures" / "stale.png").exists() and (out / "report.md").is_file()


def _speed_json(tmp_path: Path) -> Path:
    stages = {s: {"median_ms": 10.0, "iqr_ms": 1.0} for s in ("detector", "qnet", "ynet")}
    result = {"device": "cpu", "threads": 2, "images": 1, "repeats": 1, "warmup": 0,
              "models": {"cascade": {"stages": stages, "total": {"median_ms": 31.0, "iqr_ms": 2.0}, "fps": 32.3}}}  # fmt: skip
    path = tmp_path / "speed.json"
    path.write_text(json.dumps(result))
    return path


def _not_a_run(kind: str, root: Path) -> Path:
    """A path that is no run: absent, an empty folder, JSON of another kind, broken JSON, an unfinished run, a
    crossval folder whose summary has no methods."""
    path = root / kind
    if kind == "empty":
        path.mkdir()
    elif kind.endswith(".json"):
        path.write_text('{"a": 1}' if kind == "other.json" else "{")
    elif kind == "unfinished":
        path.mkdir()
        (path / "config.yaml").write_text("net: ynet\nconfig: {}\n")
    elif kind == "crossval":
        path.mkdir()
        (path / "crossval.json").write_text(json.dumps({"split": "image-5fold-seed0", "methods": []}))
    return path


@pytest.mark.parametrize(
    "kind, message",
    [
        ("absent", "no such file or directory"),
        ("empty", "not a run of a known kind"),
        ("other.json", "not a run of a known kind"),
        ("broken.json", "is not valid JSON"),
        ("unfinished", "without summary.json"),
        ("crossval", "not a cross-validation summary"),
    ],
)
def test_a_path_that_is_no_run_is_one_line_and_nothing_is_written(tmp_path, capsys, kind, message):
    bad = _not_a_run(kind, tmp_path)
    out = tmp_path / "report"
    assert eval_main(["report", str(_speed_json(tmp_path)), str(bad), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and str(bad) in err
    assert not out.exists()


def test_a_failure_while_writing_leaves_nothing_at_the_output(tmp_path, monkeypatch):
    from evaluate.report import speed

    def broken(run):
        raise RuntimeError("disk full")

    monkeypatch.setattr(speed, "chart", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_report([_speed_json(tmp_path)], tmp_path / "report")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["speed.json"]


def test_a_folder_holding_other_files_is_refused_and_kept(tmp_path, capsys):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("years of work")
    assert eval_main(["report", str(_speed_json(tmp_path)), "-o", str(out)]) == 2
    assert "not a report" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["chapter1.tex"]


def test_the_shown_samples_are_fixed_by_correctness_iou_and_id():
    given = [("c", True, 0.5), ("a", True, 0.5), ("b", False, 0.9), ("d", True, 0.9), ("e", False, 0.1),
             ("f", False, 0.1)]  # fmt: skip
    results = [picks.Outcome(i, sid, ok, iou) for i, (sid, ok, iou) in enumerate(given)]
    best, worst = picks.pick(results, 2)
    assert [o.sample_id for o in best] == ["d", "a"]
    assert [o.sample_id for o in worst] == ["e", "f"]
    best, worst = picks.pick(results[:2], 2)
    assert len(best) == 2 and worst == []


def test_heat_maps_land_where_their_crops_came_from():
    q = np.ones((16, 16), np.float32)
    matrix = crop_matrix(60.0, 30.0, 20.0, 16, angle_deg=0.0)
    image = qmaps.in_image(qmaps.QMaps([(q, matrix)], [(60.0, 30.0, 1.0)]), (64, 96))
    rows, cols = np.nonzero(np.isfinite(image))
    assert abs(cols.mean() - 60) < 1 and abs(rows.mean() - 30) < 1
    assert 17 <= cols.max() - cols.min() + 1 <= 21 and np.isnan(image[0, 0])


def test_every_label_group_holds_every_grasp_once():
    label = np.concatenate([(np.array(ynetbins.ROTATIONS) + base) % 180 for base in (3, 47, 128)])
    errors = np.arange(len(label), dtype=float) % 7
    result = ynetbins.per_group(errors, label, np.full(len(label), -1), 3)
    assert np.isfinite(result.ynet).all() and np.isnan(result.mask).all()
    assert result.ynet[0] == pytest.approx(errors[label // 10 == 0].mean())


def test_sim_results_are_read_from_the_run_its_summary_or_the_printed_json(tmp_path):
    folder = _sim(tmp_path)
    printed = tmp_path / "printed.json"
    printed.write_text(json.dumps(json.loads((folder / "summary.json").read_text())["results"]))
    from_dir, from_summary, from_json = (load_run(p) for p in (folder, folder / "summary.json", printed))
    assert from_dir.kind == from_summary.kind == from_json.kind == "sim"
    assert from_dir.results == from_summary.results == from_json.results
    assert from_summary.path == folder and from_dir.settings["seed"] == 3 and from_json.settings == {}


def test_a_predictions_files_options_give_the_cascade_that_made_them():
    """Files written before the proposal options ran the bundle's own proposals without a second look."""
    from evaluate.cascade import CascadeOptions

    assert qmaps.cascade_options({"top": 5}) == CascadeOptions(proposals=0, second_look=0)
    assert qmaps.cascade_options({"proposals": 1000, "top": 5}) == CascadeOptions(
        proposals=1000, second_look=0
    )
    recorded = {"point": "centre", "proposals": 0, "second_look": 1000, "top": 5}
    assert qmaps.cascade_options(recorded) == CascadeOptions(point="centre")
    assert qmaps.cascade_options("not a dict") == CascadeOptions()
