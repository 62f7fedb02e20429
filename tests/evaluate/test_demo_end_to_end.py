"""The whole chain: a shrunken `make demo` (python -m evaluate.demo --quick) from nothing to a report."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from evaluate.demo import CAPTURE_SEEDS, REALDATA
from evaluate.report import fmt
from evaluate.report.sim import label
from graspdata.format import GraspFile

pytestmark = pytest.mark.slow
NETS = ("detector", "ynet", "qnet", "ggcnn2")


def _rows_with(lines: list[str], name: str, cells: list[str]) -> list[str]:
    """The table rows with a cell `name` holding every one of `cells`."""
    return [line for line in lines if f"| {name} | " in line and all(c in line for c in cells)]


def test_a_shrunken_demo_runs_end_to_end_and_its_report_holds_this_runs_numbers(tmp_path):
    out = tmp_path / "demo"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-m", "evaluate.demo", "--quick", "-o", str(out)],
        capture_output=True, text=True, env=env, timeout=1800,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "report" in result.stdout and "demo finished" in result.stdout
    for bundle in ("cascade", "ggcnn2"):
        assert (out / "bundles" / bundle / "bundle.json").is_file()
    report = (out / "report" / "report.md").read_text()
    assert "## Headline" in report and any(p.suffix == ".png" for p in (out / "report").rglob("*"))
    lines = report.splitlines()
    sim = json.loads((out / "eval" / "sim" / "summary.json").read_text())["results"]
    for method in ("cascade", "random", "heuristic"):
        entries = [sim[kind][method] for kind in ("single", "multiple", "occluded", "cluttered")]
        assert all(e["attempts"] > 0 for e in entries), method
        assert all(e["camera"] == "calibrated" for e in entries), method  # placed as a robot would
        assert all(("true" in e) == (method == "cascade") for e in entries), method  # the true pose beside
        cells = [fmt.rate(e["rate"], e["ci"], e["successes"], e["attempts"]) for e in entries]
        cells.append(f"{fmt.pct(entries[-1]['cleared'])} cleared")
        assert len(_rows_with(lines, label(method), cells)) == 1, (method, cells)  # its Table III row
    speed = json.loads((out / "eval" / "speed.json").read_text())
    assert speed["warmup"] == speed["images"]  # every image warmed once before the timed calls
    assert speed["sampling_setup"]["repeats"] == 1 < speed["repeats"]  # the slow baseline: one pass
    run = json.loads((out / "eval" / "sim" / "run.json").read_text())
    assert run["seed"] >= 1000 and run["calibration"]  # an untouched seed, and the calibrated camera
    ablation = json.loads((out / "eval" / "ablate" / "ablate.json").read_text())
    assert {row["method"] for row in ablation} >= {"cascade", "oracle detector", "ggcnn2"}
    for row in ablation:
        assert row["scored"] > 0
        cells = [f"{row['correct']} / {row['scored']}", fmt.pct(row["accuracy"])]
        assert _rows_with(lines, row["method"], cells), row
    for name in ("detector-ap-sim", "detector-ap"):  # the detector's AP on the untouched test scenes, by kind
        kinds = json.loads((out / "eval" / f"{name}.json").read_text())["kinds"]
        assert set(kinds) == {"all", "single", "multiple", "occluded", "cluttered"}, name  # ids name kinds
        every = kinds["all"]
        assert every["images"] == sum(v["images"] for k, v in kinds.items() if k != "all") > 0
        row = f"| all | {every['images']} | {every['objects']} |"
        assert any(line.startswith(row) for line in lines), name
    for bundle, nets in (("cascade-sim", ["ynet", "qnet"]), ("ggcnn2-sim", ["ggcnn2"])):
        record = json.loads((out / "eval" / f"score-{bundle}.json").read_text())  # each test figure, on fold1
        assert record["split"].endswith("/fold1") and list(record["networks"]) == nets, bundle
        for net, scored in record["networks"].items():  # beside its selection figure, not marked as seen
            assert f"score run score-{bundle} (held-out.h5, {record['split']}): {net} " in report, net
            assert scored["selection"]["split"].endswith("/fold0"), net
    assert "NOT a test part" not in report and "not at hand" not in report  # checked, and held out
    for name, seed in CAPTURE_SEEDS.items():  # each capture on its seed (test objects': none a decision saw)
        with GraspFile(out / "data" / f"{name}.h5") as f:
            assert all(i.startswith(f"sim/s{seed}-") for i in f.ids), name
    if REALDATA.is_dir():
        # CI has it: fine-tuned on the real folds, where the detector keeps BatchNorm's statistics (GG-CNN2 has none)
        frozen = {net: "freeze_bn: true" in (out / "runs" / net / "config.yaml").read_text() for net in NETS}
        assert frozen == {"detector": True, "ynet": False, "qnet": False, "ggcnn2": False}
        assert (out / "eval" / "ablate-real" / "ablate.json").is_file()
