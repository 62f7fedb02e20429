"""Crossval runs in the report: the directory `grasp-eval crossval` writes is recognised, its table gives every
method's test-fold mean +- std, fold values and pooled hits (the baselines labelled), says that nothing chose a
checkpoint, and its chart and headline show the same; on real images the cascade's samples of every fold."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from matplotlib.collections import PathCollection
from PIL import Image

from evaluate.crossval import Plan, claim, crossval
from evaluate.report import crossval as report_crossval
from evaluate.report import headline, real, write_report
from evaluate.report.options import Options
from evaluate.report.runs import load_run
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.splits import SplitSpec, add_splits
from tests.evaluate.test_report_real import make_real
from tests.evaluate.tinybundles import patch_blob_detector
from train.bundle import CASCADE

OPTIONS = Options(samples=1, ynet_grasps=3, progress=False, real_rows=6)
PLAN = {"kind": "image", "folds": 2, "seed": 0, "nets": ("cascade",), "preset": "demo-cpu", "device": "cpu"}


def _finished_fold_runs(root: Path, bundle: Path) -> None:
    """Fold runs as grasp-crossval leaves them (finished, with the protocol's config) and the fold's bundle,
    here the tiny cascade, so that the real crossval command goes on to predict and score every fold."""
    for net in CASCADE:
        run = root / "runs" / net
        run.mkdir(parents=True)
        (run / "summary.json").write_text(json.dumps({"net": net, "step": 2, "steps": 2}))
        config = {"val_fold": False, "keep_best": False, "early_stop": 0, "split": "image-2fold-seed0"}
        (run / "config.yaml").write_text(yaml.safe_dump({"net": net, "config": config}))
    (root / "bundles").mkdir()
    (root / "bundles" / "cascade").symlink_to(bundle, target_is_directory=True)


@pytest.fixture(scope="module")
def cv(tiny, tmp_path_factory) -> Path:
    """A 2-fold crossval directory over a small file of (labelled) Cornell images, made by grasp-eval crossval."""
    root = tmp_path_factory.mktemp("report-crossval")
    data = make_real(root / "real.h5")
    add_splits(data, [SplitSpec(kind="image", folds=2, seed=0)])
    out, plan = root / "cv", Plan(data=[data], quiet=True, **PLAN)
    claim(plan, out)  # the plan first, as grasp-eval crossval writes it, then the finished runs it resumes
    for fold in range(2):
        _finished_fold_runs(out / f"fold{fold}", tiny.bundle)
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with pytest.MonkeyPatch.context() as mp:
            patch_blob_detector(mp)
            crossval(plan, out)
    finally:
        torch.set_num_threads(before)
    return out


def _expected_cells(summary: dict) -> dict[str, str]:
    """method -> 'mean% ± std' computed here from the per-fold rows."""
    out = {}
    for method in {r["method"] for r in summary["folds"]}:
        accs = [r["accuracy"] for r in summary["folds"] if r["method"] == method]
        out[method] = f"{100 * np.mean(accs):.1f}% ± {100 * np.std(accs, ddof=1):.1f}"
    return out


def test_a_crossval_directory_is_recognised_from_the_folder_or_its_json(cv):
    assert load_run(cv).kind == load_run(cv / "crossval.json").kind == "crossval"
    assert load_run(cv / "crossval.json").path == cv and load_run(cv).folds == [0, 1]


def test_the_table_has_every_method_with_mean_std_folds_and_pooled_hits(cv, tmp_path, blob_detector):
    summary = json.loads((cv / "crossval.json").read_text())
    out = tmp_path / "report"
    text = write_report([cv], out, OPTIONS).read_text()
    roles = {"cascade": "trained per fold", "depth heuristic": "baseline (no training)",
             "mask heuristic (true masks)": "baseline (no training)",
             "random grasp (true masks)": "baseline (no training)",
             "cascade (oracle detector)": "analysis: the same bundle given the true masks",
             "cascade (likeliest detection kept)": "analysis: the same bundle keeping its likeliest detection"}  # fmt: skip
    cells = _expected_cells(summary)
    assert set(cells) == set(roles)
    for m in summary["methods"]:
        folds = " / ".join(f"{100 * a:.1f}%" for a in m["folds"])
        row = f"| {m['method']} | {roles[m['method']]} | {cells[m['method']]} | {folds} | {m['correct']} / {m['scored']} |"
        assert row in text
        assert m["scored"] == 8  # every sample once, by the fold that holds it
    assert "Test-fold figures of a 2-fold cross-validation (image-2fold-seed0" in text
    assert "nothing chose a checkpoint" in text and "`val_fold=false keep_best=false`" in text
    assert "The config.yaml of all 6 fold training runs confirms it." in text
    names = {p.stem for p in (out / "figures").glob("*.png")}
    assert {"crossval-cv", "crossval-cv-real-real"} <= names
    for png in (out / "figures").glob("*.png"):
        with Image.open(png) as image:
            image.verify()


def test_the_headline_leads_with_the_cascade_against_the_baselines(cv):
    summary = json.loads((cv / "crossval.json").read_text())
    cells = _expected_cells(summary)
    (line,) = [x for x in headline([cv]).splitlines() if x.startswith("- Cross-validation")]
    assert line.startswith(
        "- Cross-validation (real, image-2fold-seed0, 2 test folds, nothing chose a checkpoint)"
    )
    assert f"cascade {cells['cascade']} over the folds" in line
    assert f"against the baselines depth heuristic {cells['depth heuristic']}" in line


def test_the_chart_has_a_bar_per_method_at_its_mean_and_the_folds_as_dots(cv):
    run = load_run(cv)
    (ax,) = report_crossval.chart(run).axes
    means = sorted(round(100 * m["mean"], 6) for m in run.methods)
    assert sorted(round(p.get_width(), 6) for p in ax.patches) == means
    dots = sorted(
        round(float(x), 6)
        for c in ax.collections
        if isinstance(c, PathCollection)
        for x in c.get_offsets()[:, 0]
    )
    assert dots == sorted(round(100 * a, 6) for m in run.methods for a in m["folds"])
    assert "depth heuristic (baseline)" in [t.get_text() for t in ax.get_yticklabels()]


def test_the_real_image_rows_come_from_every_fold_with_its_own_predictions(cv, blob_detector):
    runs = [
        real.scored(
            cv / f"fold{i}/eval/real/cascade/predictions.h5", f"fold {i}", cv / f"fold{i}/bundles/cascade"
        )
        for i in range(2)
    ]
    with GraspFile(cv.parent / "real.h5") as f:
        rows = real.rows(f, runs, OPTIONS)
    labels = {r.title.split("(")[1].split(")")[0] for r in rows}
    assert len(rows) == 6 and labels == {"fold 0", "fold 1"}
    for r in rows:
        sid, fold = r.title.split(" (")[0], int(r.title.split("(fold ")[1][0])
        pred = runs[fold].pred
        np.testing.assert_array_equal(r.grasps, pred.grasps(pred.sample_id.index(sid))[0])
        assert r.candidates and r.quality is not None  # the patched detector finds the blob on re-run too


def test_a_fold_run_that_kept_its_best_checkpoint_is_named(cv, tmp_path):
    copy = tmp_path / "cv"
    copy.mkdir()
    shutil.copy(cv / "crossval.json", copy / "crossval.json")
    assert "not at hand" in report_crossval.checked(load_run(copy))
    run = copy / "fold1" / "runs" / "qnet"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(
        yaml.safe_dump({"net": "qnet", "config": {"val_fold": True, "keep_best": True}})
    )
    text = report_crossval.checked(load_run(copy))
    assert text.startswith("But") and "fold1/runs/qnet" in text


def test_a_broken_crossval_summary_is_one_line(tmp_path):
    folder = tmp_path / "cv"
    folder.mkdir()
    (folder / "crossval.json").write_text(json.dumps({"split": "x", "methods": [{"method": "cascade"}]}))
    with pytest.raises(GraspDataError, match="not a cross-validation summary"):
        load_run(folder)


def test_fold_runs_that_ended_with_a_warning_are_named_in_the_protocol(cv):
    from evaluate.report.crossval import protocol

    run = load_run(cv)
    assert "ended with a warning" not in protocol(run)
    run.summary["warnings"] = {"fold0": {"grconvnet": "collapsed"}, "fold1": {"grconvnet": "collapsed"}}
    assert protocol(run).endswith("what it says (crossval.md): fold0 grconvnet, fold1 grconvnet.")
