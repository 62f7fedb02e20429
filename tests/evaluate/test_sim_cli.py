"""`grasp-eval sim` end to end in PyBullet: the JSON layout, reproducibility across worker counts, resume, refusals."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from evaluate.cli import main
from graspdata.sim.camera import Camera, CameraConfig

BASE = ["sim", "--methods", "random,heuristic,oracle", "--kind", "all", "--scenes", "1", "--seed", "5",
        "--objects-per-round", "2", "--quiet", "--json"]  # fmt: skip
KINDS = ["single", "multiple", "occluded", "cluttered"]
FIELDS = {"successes", "attempts", "rate", "ci", "reasons", "seconds"}
RETRIEVAL = {"first_attempt", "first_attempt_ci", "first_successes", "grasp_attempts"}


def _run(capsys, *args: str) -> tuple[int, str, str]:
    code = main([*args])
    out, err = capsys.readouterr()
    return code, out, err


def _lines(run_dir: Path) -> tuple[list[dict], list[dict]]:
    """(trial records, scene records without their timings)."""
    records = [json.loads(line) for line in (run_dir / "trials.jsonl").read_text().splitlines()]
    scenes = [{k: v for k, v in r.items() if k != "seconds"} for r in records if "scene" in r]
    return [r for r in records if "scene" not in r], scenes


def _calibration(path: Path) -> Path:
    """A simulated calibration 4 mm and 0.3 deg off the camera it calibrated."""
    truth = Camera.from_config(CameraConfig()).pose
    c, s = np.cos(np.deg2rad(0.3)), np.sin(np.deg2rad(0.3))
    error = np.array([[c, -s, 0, 0.004], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    record = {"format": "graspkit-calibration", "version": 1, "camera_to_world": (truth @ error).tolist(),
              "truth": truth.tolist()}  # fmt: skip
    path.write_text(json.dumps(record))
    return path


@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("sim") / "run"
    assert main([*BASE, "--workers", "1", "-o", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())["results"]


def test_the_summary_has_every_kind_and_method_and_the_tables_are_written(baseline_run):
    out, summary = baseline_run
    assert list(summary) == KINDS
    for kind, methods in summary.items():
        assert list(methods) == ["random", "heuristic", "oracle"]
        for result in methods.values():
            assert set(result) >= FIELDS and ("cleared" in result) == (kind == "cluttered")
            assert (set(result) >= RETRIEVAL) == (kind == "occluded")
            assert (
                0 <= result["successes"] <= result["attempts"]
                and sum(result["reasons"].values()) <= result["attempts"]
            )
    table = (out / "table.md").read_text()
    oracle = summary["single"]["oracle"]
    assert f"| oracle | {oracle['successes']} | {oracle['attempts']} |" in table
    rows = (out / "table.csv").read_text().splitlines()
    assert rows[0].startswith("kind,method,camera,successes") and len(rows) == 1 + 4 * 3
    pairs = json.loads((out / "summary.json").read_text())["paired"]  # the first method is the reference
    assert pairs["reference"] == "random" and all(set(pairs[k]) == {"heuristic", "oracle"} for k in KINDS)
    for kind in (
        "single",
        "multiple",
        "occluded",
    ):  # the discordant scenes differ as the tables' successes do
        for method, pair in pairs[kind].items():
            gap = summary[kind]["random"]["successes"] - summary[kind][method]["successes"]
            assert pair["only_reference"] - pair["only_method"] == gap, (kind, method)
    assert "## Paired against random (the same scenes)" in table
    assert table.startswith("# Simulated grasping trials: seed 5 (a tuning seed, which chose q_sigma")


def test_clutter_rounds_end_by_the_rules_and_occluded_successes_lift_the_target(baseline_run):
    trials, scenes = _lines(baseline_run[0])
    for method in ("random", "heuristic", "oracle"):
        rows = [r for r in trials if r["kind"] == "cluttered" and r["method"] == method]
        assert [r["attempt"] for r in rows] == list(range(len(rows))) and all(r["objects"] == 2 for r in rows)
        last = rows[-1]
        two_failures = len(rows) >= 2 and not rows[-1]["success"] and not rows[-2]["success"]
        assert last["remaining"] == 0 or two_failures or last["reason"] == "no_grasp_found"
    (occluded,) = [s for s in scenes if s["scene"]["kind"] == "occluded"]
    summary = baseline_run[1]["occluded"]
    for method in ("random", "heuristic", "oracle"):
        rows = [r for r in trials if r["kind"] == "occluded" and r["method"] == method]
        assert [r["attempt"] for r in rows] == list(range(len(rows))) and len(rows) <= rows[0]["objects"] + 1
        assert all(not r["success"] for r in rows[:-1])  # a retrieval ends when the target is lifted
        assert all(r["object"] == occluded["target"] for r in rows if r["success"])
        result = summary[method]
        assert result["rate"] == rows[-1]["success"] and result["first_attempt"] == rows[0]["success"]
        assert result["attempts"] == 1 and result["grasp_attempts"] == len(rows)


@pytest.mark.slow
def test_two_workers_give_the_same_records_as_one(baseline_run, tmp_path, capsys):
    out, _ = baseline_run
    code, _, _ = _run(capsys, *BASE, "--workers", "2", "-o", str(tmp_path / "two"))
    assert code == 0
    assert _lines(tmp_path / "two") == _lines(out)


def test_a_run_resumes_after_an_interruption_and_skips_what_is_recorded(baseline_run, tmp_path, capsys):
    out, summary = baseline_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    lines = (copy / "trials.jsonl").read_text().splitlines(keepends=True)
    last_scene = max(i for i, line in enumerate(lines) if '"scene"' in line[:12])
    cut = max(i for i, line in enumerate(lines[:last_scene]) if '"scene"' in line[:12]) + 2
    (copy / "trials.jsonl").write_text("".join(lines[:cut]) + lines[cut][:25])  # a block and a line cut short
    assert sum('"scene"' in line[:12] for line in lines[:cut]) == 3
    code, printed, _ = _run(capsys, *BASE, "--workers", "1", "-o", str(copy))
    assert code == 0 and _untimed(json.loads(printed)) == _untimed(summary)
    assert _lines(copy) == _lines(out)
    before = (copy / "trials.jsonl").read_bytes()
    assert _run(capsys, *BASE, "--workers", "1", "-o", str(copy))[0] == 0
    assert (copy / "trials.jsonl").read_bytes() == before  # nothing left to run


def _untimed(summary: dict) -> dict:
    """The summary without the timings (a re-run scene takes another time)."""
    return {kind: {m: {k: v for k, v in r.items() if k != "seconds"} for m, r in methods.items()}
            for kind, methods in summary.items()}  # fmt: skip


def test_a_run_directory_with_other_settings_is_refused(tmp_path, capsys):
    (tmp_path / "run.json").write_text(json.dumps({"format": "graspkit-sim-eval", "seed": 0}))
    code, _, err = _run(capsys, *BASE, "--workers", "1", "-o", str(tmp_path))
    assert code == 2 and "other settings" in err and len(err.strip().splitlines()) == 1


def test_run_directories_of_the_former_rules_are_refused(baseline_run, tmp_path, capsys):
    record = json.loads((baseline_run[0] / "run.json").read_text())
    assert record["version"] == 5 and "true_camera" in record
    no_grasp = {**record, "version": 4}  # a peer made no grasp where nothing cleared its threshold
    rebuilt = {**record, "version": 3}  # a scene rebuilt for every method's round
    placed = {k: v for k, v in record.items() if k != "true_camera"} | {"version": 2}  # the true camera first
    for n, old in enumerate((no_grasp, rebuilt, placed)):
        (tmp_path / str(n)).mkdir()
        (tmp_path / str(n) / "run.json").write_text(json.dumps(old))
        code, _, err = _run(capsys, *BASE, "--workers", "1", "-o", str(tmp_path / str(n)))
        assert code == 2 and "other settings" in err and not (tmp_path / str(n) / "trials.jsonl").exists()


def test_single_scenes_place_by_the_true_camera_only_the_methods_named(tmp_path, capsys):
    args = ["sim", "--methods", "random,oracle", "--kind", "single", "--scenes", "1", "--seed", "5", "--quiet",
            "--json", "--workers", "1", "--calibration", str(_calibration(tmp_path / "c.json")),
            "--true-camera", "oracle", "-o", str(tmp_path / "run")]  # fmt: skip
    code, printed, _ = _run(capsys, *args)
    assert code == 0
    single = json.loads(printed)["single"]
    assert single["random"]["camera"] == single["oracle"]["camera"] == "calibrated"
    assert "true" in single["oracle"] and "true" not in single["random"]
    trials, _ = _lines(tmp_path / "run")
    assert sorted((r["method"], r["camera"]) for r in trials) == [
        ("oracle", "calibrated"), ("oracle", "true"), ("random", "calibrated")]  # fmt: skip


def _fake_bundle(path: Path, kind: str, networks: list[str]) -> Path:
    path.mkdir()
    index = {"format": "graspkit-bundle", "version": 1, "kind": kind, "networks": {n: {} for n in networks}}
    (path / "bundle.json").write_text(json.dumps(index))
    return path


@pytest.mark.parametrize(
    "args, message",
    [
        (["--kind", "pile"], "unknown scene kind 'pile'"),
        (["--methods", "random,magic"], "unknown method magic"),
        (["--methods", "cascade"], "need --model"),
        (["--model", "{missing}"], "not a model bundle"),
        (["--model", "{peer}"], "--model needs a cascade bundle, this is a generative bundle"),
        (["--peer", "{cascade}"], "--peer needs a peer's (generative) bundle, this is a cascade bundle"),
        (["--scenes", "0"], "--scenes must be at least 1"),
        (["--calibration", "{missing}"], "no such calibration file"),
        (["--true-camera", "random"], "--true-camera needs --calibration"),
        (
            ["--calibration", "{calib}", "--true-camera", "random,magic"],
            "--true-camera: magic is not a method",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    paths = {"missing": tmp_path / "nothing", "peer": _fake_bundle(tmp_path / "p", "generative", ["ggcnn2"]),
             "cascade": _fake_bundle(tmp_path / "c", "cascade", ["detector", "ynet", "qnet"]),
             "calib": _calibration(tmp_path / "calib.json")}  # fmt: skip
    args = [a.format(**paths) for a in args]
    code, _, err = _run(capsys, "sim", "--scenes", "1", "-o", str(tmp_path / "run"), *args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


@pytest.fixture(scope="module")
def tiny_bundles(tmp_path_factory) -> tuple[Path, Path]:
    """A cascade and a GG-CNN2 bundle trained for one step on four captured scenes of train objects."""
    from graspdata.cli import main as graspdata_main
    from train.cli import main as train_main

    root = tmp_path_factory.mktemp("bundles")
    data = str(root / "tiny.h5")
    capture = ["capture", "--scenes", "4", "--size", "120", "160", "--candidates", "3", "--workers", "1"]
    assert graspdata_main([*capture, "--quiet", "-o", str(root / "cap")]) == 0
    assert graspdata_main(["convert", "sim", str(root / "cap"), "-o", data]) == 0
    assert graspdata_main(["split", data, "--kind", "image", "--fractions", "0.5,0.25,0.25"]) == 0
    sets = {
        "detector": ["batch_size=1", "image_size=[60,80]", "fpn_channels=16", "warmup_steps=0"],
        "ynet": ["batch_size=2", "fc_width=8", "crop_size=32"],
        "qnet": ["batch_size=2", "crop_size=32"],
        "ggcnn2": ["batch_size=1", "crop_size=64"],
    }
    common = [
        "steps=1",
        "val_every=1",
        "checkpoint_every=1",
        "log_every=1",
        "val_limit=1",
        "workers=0",
        "device=cpu",
    ]
    for net, extra in sets.items():
        args = [net, "--preset", "demo-cpu", "--data", data, "--split", "image-50-25-25-seed0"]
        assert train_main([*args, "--set", *common, *extra, "--out", str(root / net)]) == 0
    cascade = ["bundle", "--detector", str(root / "detector"), "--ynet", str(root / "ynet")]
    assert train_main([*cascade, "--qnet", str(root / "qnet"), "-o", str(root / "cascade")]) == 0
    assert train_main(["bundle", "--generative", str(root / "ggcnn2"), "-o", str(root / "ggcnn2b")]) == 0
    return root / "cascade", root / "ggcnn2b"


@pytest.mark.slow
def test_the_cascade_its_ablation_and_a_peer_run_beside_the_baselines(tiny_bundles, tmp_path, capsys):
    cascade, peer = tiny_bundles
    calibration = _calibration(tmp_path / "calib.json")
    args = ["sim", "--model", str(cascade), "--peer", str(peer), "--kind", "occluded", "--scenes", "1",
            "--score-threshold", "0", "--calibration", str(calibration), "--true-camera", "cascade,ggcnn2",
            "--workers", "1", "--quiet", "--json"]  # fmt: skip
    code, printed, _ = _run(capsys, *args, "-o", str(tmp_path / "run"))
    assert code == 0
    methods = json.loads(printed)["occluded"]
    assert list(methods) == ["cascade", "cascade-oracle-target", "centre", "unchecked", "ggcnn2", "random",
                             "heuristic", "heuristic-checked", "oracle"]  # fmt: skip
    assert all(
        m["attempts"] == 1 and m["camera"] == "calibrated" for m in methods.values()
    )  # as a robot would
    assert {m for m, e in methods.items() if "true" in e} == {"cascade", "ggcnn2"}  # and by the true pose
    assert methods["cascade"]["true"]["attempts"] == 1
    trials, _ = _lines(tmp_path / "run")
    assert {(r["method"], r["camera"]) for r in trials if r["camera"] == "true"} == {
        ("cascade", "true"),
        ("ggcnn2", "true"),
    }
    cascade_rows = [r for r in trials if r["method"] == "cascade"]
    assert all(r["grasp"] is None or r["grasp"]["opening_m"] > 0 for r in cascade_rows)
