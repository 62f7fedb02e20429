"""The whole chain: a shrunken `make demo` (python -m evaluate.demo --quick) from nothing to a report."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from evaluate.report import fmt

pytestmark = pytest.mark.slow


def test_a_shrunken_demo_runs_end_to_end_and_its_report_holds_this_runs_numbers(tmp_path):
    out = tmp_path / "demo"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-m", "evaluate.demo", "--quick", "-o", str(out)],
        capture_output=True, text=True, env=env, timeout=900,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "report" in result.stdout and "demo finished" in result.stdout
    for bundle in ("cascade", "grconvnet"):
        assert (out / "bundles" / bundle / "bundle.json").is_file()
    report = (out / "report" / "report.md").read_text()
    assert "## Headline" in report and any(p.suffix == ".png" for p in (out / "report").rglob("*"))
    sim = json.loads((out / "eval" / "sim" / "summary.json").read_text())["results"]
    for kind in ("single", "multiple", "occluded", "cluttered"):
        for method in ("cascade", "random", "heuristic"):
            assert fmt.pct(sim[kind][method]["rate"]) in report, (kind, method)
    ablation = json.loads((out / "eval" / "ablate" / "ablate.json").read_text())
    assert {row["method"] for row in ablation} >= {"cascade", "oracle detector", "grconvnet"}
    assert fmt.pct(ablation[0]["accuracy"]) in report
