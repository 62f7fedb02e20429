"""The simulation tables keep their units apart: one mean over the per-scene kinds (single, multiple, occluded),
clutter's success per attempt and share cleared beside it, never averaged in."""

from __future__ import annotations

import json

import pytest

from evaluate.report import sim as report_sim
from evaluate.report.plot import Figures
from evaluate.report.runs import load_run
from evaluate.sim.report import below_threshold_note, entry, markdown, overview, retrieval_entry, scene_mean
from evaluate.sim.trials import FAILURES


def _e(successes: int, attempts: int, **extra) -> dict:
    return {"successes": successes, "attempts": attempts, "rate": successes / attempts, "ci": [0.1, 0.9],
            "reasons": dict.fromkeys(FAILURES, 0), "seconds": 1.0, **extra}  # fmt: skip


SUMMARY = {
    "single": {"cascade": _e(19, 20), "random": _e(19, 20)},
    "multiple": {"cascade": _e(18, 20), "random": _e(14, 20)},
    "occluded": {"cascade": _e(11, 20), "random": _e(7, 20)},
    "cluttered": {"cascade": _e(83, 105, cleared=0.83), "random": _e(51, 93, cleared=0.51)},
}


def test_the_mean_is_over_the_per_scene_kinds_only():
    rates = {kind: SUMMARY[kind]["cascade"]["rate"] for kind in SUMMARY}
    assert scene_mean(rates) == pytest.approx(
        (19 + 18 + 11) / 60
    )  # 80.0%, not the 79.8% with clutter's 79.0% averaged in
    assert scene_mean({"single": 0.5, "cluttered": 0.9}) is None  # one per-scene kind: no mean


def test_table_md_gives_the_mean_and_then_clutter_per_attempt():
    head, _, cascade, random = overview(SUMMARY)
    assert (
        head == "| method | single | multiple | occluded | mean of single, multiple, occluded | cluttered |"
    )
    assert cascade.endswith("| 55.0% (11/20) | 80.0% | 79.0% (83/105) per attempt, 83.0% cleared |")
    assert "| 66.7% | 54.8% (51/93) per attempt, 51.0% cleared |" in random


def test_the_reports_headline_and_table3_keep_clutter_beside_the_mean(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps(SUMMARY))
    run = load_run(tmp_path / "summary.json")
    (line,) = report_sim.headline([run])
    assert "cascade 95.0% [10.0-90.0%], 90.0% [10.0-90.0%], 55.0% [10.0-90.0%] (mean 80.0%); " in line
    assert "cluttered 79.0% [10.0-90.0%] per attempt (83.0% cleared)" in line
    assert (
        "random grasp on the true mask 95 / 70 / 35% (mean 66.7%), cluttered 55% per attempt (51.0% cleared)"
        in line
    )
    head, _, cascade, _ = report_sim.table3(run)
    assert (
        head
        == "| method | single | multiple | occluded | mean of single, multiple, occluded | cluttered (per attempt) |"
    )
    assert "| 80.0% | 79.0% [10.0-90.0%] (83/105), 83.0% cleared |" in cascade


RETRIEVED = {
    **SUMMARY,
    "occluded": {
        "cascade": _e(
            18, 20, first_attempt=0.55, first_attempt_ci=[0.3, 0.7], first_successes=11, grasp_attempts=31
        ),
        "cascade-oracle-target": _e(
            12, 20, first_attempt=0.5, first_attempt_ci=[0.3, 0.7], first_successes=10, grasp_attempts=40
        ),
        "random": _e(
            7, 20, first_attempt=0.25, first_attempt_ci=[0.1, 0.5], first_successes=5, grasp_attempts=50
        ),
    },
}


def test_occluded_cells_give_the_retrieval_and_the_first_attempt_and_its_rate_enters_the_mean():
    _, _, cascade, oracle_target, random = overview(RETRIEVED)
    assert "| 90.0% (18/20), first attempt 55.0% (11/20) | 91.7% |" in cascade  # (95 + 90 + 90) / 3
    assert random.startswith("| random | 95.0% (19/20) |")  # the one-kind row keeps its place
    assert (
        oracle_target
        == "| cascade-oracle-target | - | - | 60.0% (12/20), first attempt 50.0% (10/20) | - | - |"
    )


def test_the_reports_table3_and_headline_give_both_occluded_rates(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps(RETRIEVED))
    run = load_run(tmp_path / "summary.json")
    (line,) = report_sim.headline([run])
    assert "90.0% [10.0-90.0%] (first attempt 55.0% [30.0-70.0%]) (mean 91.7%)" in line
    assert "random grasp on the true mask 95 / 70 / 35 (first attempt 25)% (mean 66.7%)" in line
    rows = report_sim.table3(run)
    cascade = next(r for r in rows if r.startswith("| cascade |"))
    assert "| retrieved 90.0% [10.0-90.0%] (18/20); first attempt 55.0% [30.0-70.0%] (11/20) |" in cascade
    oracle_target = next(r for r in rows if r.startswith("| cascade, target given by its true mask"))
    assert oracle_target.split(" | ")[1:3] == ["-", "-"]


def _placed_summary(version: int) -> dict:
    """One kind, the cascade run under both cameras (calibrated 12/20, true 18/20), random under its primary one:
    v3 names the primary placement (calibrated) and nests the true pose; v2 had the true pose first."""
    calibrated, true = _e(12, 20), _e(18, 20)
    if version == 3:
        cascade = {**calibrated, "camera": "calibrated", "true": true}
        random = {**_e(5, 20), "camera": "calibrated"}
    else:
        cascade, random = {**true, "calibrated": calibrated}, {**_e(5, 20), "calibrated": _e(5, 20)}
    return {"results": {"single": {"cascade": cascade, "random": random}}, "scenes": {"single": {"scenes": 20}},
            "run": {"seed": 1000, "calibration": "calib.json"}}  # fmt: skip


@pytest.mark.parametrize("version", [2, 3])
def test_each_row_names_the_camera_that_placed_its_grasps(tmp_path, version):
    (tmp_path / "summary.json").write_text(json.dumps(_placed_summary(version)))
    run = load_run(tmp_path / "summary.json")
    rows = {row.split(" | ")[0].removeprefix("| "): row for row in report_sim.table3(run)[2:]}
    if version == 3:
        assert "60.0%" in rows["cascade"] and "90.0%" in rows["cascade (true camera)"]
        # random ran under the calibration only
        assert "random grasp on the true mask (true camera)" not in rows
        assert "grasps placed by the calibrated camera" in report_sim.headline([run])[0]
        lines = overview(run.results)
        assert lines[2].startswith("| cascade | 60.0%") and lines[3].startswith(
            "| cascade (true camera) | 90.0%"
        )
    else:
        assert "90.0%" in rows["cascade"] and "60.0%" in rows["cascade (calibrated camera)"]
        assert "calibrated camera" not in report_sim.headline([run])[0]
    text = "\n".join(report_sim.section([run], report_sim.plot.Figures(tmp_path)))
    camera = "hand-eye calibrated camera" if version == 3 else "grasps placed by the true camera"
    assert camera in text


def test_a_peers_grasps_below_its_threshold_are_counted_over_its_grasp_attempts_and_noted():
    rows = [{"success": s, "reason": r, "below_threshold": b, "index": i, "attempt": 0}
            for i, (s, r, b) in enumerate([(True, "success", True), (False, "collision", True),
                                           (False, "slipped", False)])]  # fmt: skip
    assert entry(rows, clutter=False)["below_threshold"] == 2
    retrieval = [{**rows[0], "attempt": 1, "index": 0}, {**rows[1], "index": 0}, rows[2]]
    assert retrieval_entry(retrieval)["below_threshold"] == 2  # over every grasp attempt, not the scenes'
    note = below_threshold_note("grconvnet", [entry(rows, False), retrieval_entry(retrieval)])
    assert note == ("- grconvnet: 4 of its 6 attempts grasped at a peak below its quality threshold, where its "
                    "own decoding finds no grasp.")  # fmt: skip
    assert below_threshold_note("cascade", [_e(19, 20)]) is None  # none counted: no line


def test_the_reports_note_the_peers_grasps_below_its_threshold(tmp_path):
    retrieval = {
        "first_attempt": 0.1,
        "first_attempt_ci": [0.0, 0.3],
        "first_successes": 2,
        "grasp_attempts": 40,
    }
    extra = {"occluded": retrieval, "cluttered": {"cleared": 0.1}}
    summary = {k: {**v, "grconvnet": _e(3, 20, below_threshold=9, **extra.get(k, {}))}
               for k, v in RETRIEVED.items()}  # fmt: skip
    notes = {k: {"scenes": 20, "objects": 1.0, "visible_median": None} for k in summary}
    assert "\n- grconvnet: 9 of its 20 attempts grasped at a peak below" in markdown(summary, notes, "t")
    assert "- cascade:" not in markdown(summary, notes, "t")
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    lines = report_sim.section([load_run(tmp_path / "summary.json")], Figures(tmp_path))
    assert f"- {report_sim.label('grconvnet')}: 36 of its 100 attempts grasped at a peak below" in "\n".join(
        lines
    )


def test_the_report_pairs_each_method_with_the_cascade_where_the_summary_has_the_pairs(tmp_path):
    pairs = {"reference": "cascade", "single": {"random": {"scenes": 20, "only_reference": 3, "only_method": 1,
             "p": 0.625}}, "cluttered": {"random": {"rounds": 20, "difference": 0.25, "ci": [0.1, 0.4]}}}  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps({"results": SUMMARY, "paired": pairs}))
    text = "\n".join(report_sim.section([load_run(tmp_path / "summary.json")], Figures(tmp_path)))
    assert "Paired against cascade on the same scenes." in text
    assert (
        f"| {report_sim.label('random')} | 3 / 1, p = 0.62 | +25.0 [+10.0, +40.0] per attempt (20 rounds) |"
        in text
    )
    (tmp_path / "summary.json").write_text(json.dumps({"results": SUMMARY}))  # written before the pairs
    assert "Paired" not in "\n".join(
        report_sim.section([load_run(tmp_path / "summary.json")], Figures(tmp_path))
    )


def test_runs_on_a_tuning_seed_are_labelled_selection_figures_and_others_are_not(tmp_path):
    from evaluate.sim.report import TUNING_SEEDS, seed_note

    assert all("selection figures" in seed_note(s) for s in TUNING_SEEDS) and set(TUNING_SEEDS) == {0, 5, 7}
    assert seed_note(4000) == seed_note(None) == "" and "seen beside two decisions" in seed_note(1000)
    for seed, labelled in ((5, True), (4000, False)):
        (tmp_path / "summary.json").write_text(json.dumps({"results": SUMMARY, "run": {"seed": seed}}))
        (line,) = report_sim.headline([load_run(tmp_path / "summary.json")])
        assert (f"seed {seed} (a tuning seed" in line) == labelled and f"seed {seed}" in line
