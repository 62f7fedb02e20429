"""The report's pictures of real images: for a file whose sources name Cornell or Jacquard, a spread of samples
(the worst included) with the picked grasp as scored, the candidates, the Q map and the height; a simulated file
keeps its best and worst figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from evaluate.cli import main as eval_main
from evaluate.predictions import read_predictions
from evaluate.rectiou import batch_polygon_iou
from evaluate.report import real, write_report
from evaluate.report.options import Options
from evaluate.report.picks import Outcome
from graspdata.cli import main as data_main
from graspdata.format import GraspFile, GraspWriter
from graspdata.geometry import params_to_corners
from tests.evaluate.tinybundles import SIZE, SPLIT
from tests.factories import make_sample

OPTIONS = Options(samples=1, ynet_grasps=3, progress=False, real_rows=6)


def make_real(path: Path, kind: str = "cornell", n: int = 8) -> Path:
    """A small unified file whose sources say it holds real images of `kind`."""
    sources = [{"kind": kind, "root": "mem"}]
    with GraspWriter(path, SIZE, depth_kind="camera_z", sources=sources, instance_mask_method="test") as w:
        for i in range(n):
            w.append(make_sample(i, SIZE).complete("full"))
    return path


def _rect(model: Path, data: Path, out: Path, *extra: str) -> Path:
    argv = ["rect", "--model", str(model), "--data", str(data), "--quiet", "-o", str(out), *extra]
    assert eval_main(argv) == 0
    return out


def _ablate(model: Path, data: Path, out: Path) -> Path:
    argv = [
        "ablate",
        "--model",
        str(model),
        "--data",
        str(data),
        "--variants",
        "cascade",
        "--quiet",
        "-o",
        str(out),
    ]
    assert eval_main(argv) == 0
    return out


@pytest.fixture(scope="module")
def rects(tiny, tmp_path_factory) -> dict[str, Path]:
    """Rect runs of the tiny cascade on a real (cornell) and a simulated file, and of the peer on the real one."""
    root = tmp_path_factory.mktemp("report-real")
    data = make_real(root / "real.h5")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        runs = {
            "real": _rect(tiny.bundle, data, root / "real", "--detector", "oracle"),
            "peer": _rect(tiny.peer, data, root / "peer"),
            "abl": _ablate(tiny.bundle, data, root / "abl"),
            "sim": _rect(
                tiny.bundle, tiny.data, root / "sim", "--detector", "oracle", "--split", f"{SPLIT}/test"
            ),
        }
    finally:
        torch.set_num_threads(before)
    return {**runs, "data": data}


def _top1_ious(pred_path: Path, data_path: Path) -> dict[str, float]:
    """Sample id -> exact IoU of its top-1 prediction with its best-overlapping positive (0 without one)."""
    pred = read_predictions(pred_path)
    out = {}
    with GraspFile(data_path) as f:
        for k, sid in enumerate(pred.sample_id):
            grasps = f.grasps(f.index_of(sid))
            positives = grasps.params[grasps.positive]
            params = pred.grasps(k)[0]
            if not len(params):
                out[sid] = 0.0
                continue
            top = np.repeat(params_to_corners(params[:1]), len(positives), axis=0)
            out[sid] = float(batch_polygon_iou(top, params_to_corners(positives)).max())
    return out


def test_sources_say_which_files_hold_real_images(tmp_path):
    for kind, expected in (("cornell", True), ("jacquard", True), ("test", False), ("sim", False)):
        with GraspFile(make_real(tmp_path / f"{kind}.h5", kind, n=1)) as f:
            assert real.is_real(f) is expected, kind


def test_the_spread_is_the_worst_then_evenly_spaced_ties_by_id():
    ious = [0.5, 0.1, 0.1, 0.9, 0.3, 0.0, 0.7, 0.6, 0.2, 0.8]  # ids s0..s9; s1 and s2 tie
    results = [Outcome(i, f"s{i}", iou > 0.25, iou) for i, iou in enumerate(ious)]
    chosen = [o.sample_id for o in real.spread(results, 6)]
    assert chosen[:2] == ["s5", "s1"]  # the two worst, the tie broken by id
    assert chosen[-1] == "s3" and len(chosen) == 6  # the best closes the spread
    assert [ious[int(s[1:])] for s in chosen] == sorted(ious[int(s[1:])] for s in chosen)
    assert [o.sample_id for o in real.spread(results[:3], 6)] == ["s1", "s2", "s0"]
    assert real.spread(results, 0) == [] and [o.sample_id for o in real.spread(results, 1)] == ["s5"]
    assert real.spread(list(reversed(results)), 6) == real.spread(
        results, 6
    )  # the input order does not matter


def test_a_real_file_gets_the_spread_figure_and_a_simulated_one_keeps_best_and_worst(rects, tmp_path):
    out = tmp_path / "report"
    text = write_report([rects["real"], rects["sim"]], out, OPTIONS).read_text()
    names = {p.stem for p in (out / "figures").glob("*.png")}
    assert "rect-real-real" in names and not {"rect-real-best", "rect-real-worst"} & names
    assert {"rect-sim-best", "rect-sim-worst"} <= names and "rect-sim-real" not in names
    assert "figures/rect-real-real.png" in text and "Real images (" in text
    with Image.open(out / "figures" / "rect-real-real.png") as image:
        assert image.size == (1040, 1380)  # 6 rows of 4 panels (ground truth, grasps, Q map, height)


def test_an_ablation_on_real_images_draws_its_full_cascade_row(rects, tmp_path):
    out = tmp_path / "report"
    text = write_report([rects["abl"]], out, OPTIONS).read_text()
    assert "figures/ablate-abl-real-real.png" in text and "the full cascade on real.h5" in text
    with Image.open(out / "figures" / "ablate-abl-real-real.png") as image:
        assert image.size == (1040, 1380)


def test_the_rows_start_with_the_worst_and_show_the_scored_top1(rects):
    pred_path = rects["real"] / "predictions.h5"
    ious = _top1_ious(pred_path, rects["data"])
    worst = min(ious, key=lambda s: (ious[s], s))
    best = max(ious, key=lambda s: (ious[s], s))
    pred = read_predictions(pred_path)
    with GraspFile(rects["data"]) as f:
        rows = real.rows(f, [real.scored(pred_path, bundle=None)], OPTIONS)
        again = real.rows(f, [real.scored(pred_path)], OPTIONS)
        truth = {r.title.split("\n")[0]: f.grasps(f.index_of(r.title.split("\n")[0])) for r in rows}
    ids = [r.title.split("\n")[0] for r in rows]
    assert len(rows) == 6 and ids[0] == worst and ids[-1] == best
    assert ids == [r.title.split("\n")[0] for r in again]
    for sid, row in zip(ids, rows, strict=True):
        k = pred.sample_id.index(sid)
        np.testing.assert_array_equal(row.grasps, pred.grasps(k)[0])  # the run's own predictions, as scored
        assert row.candidates, sid  # the oracle finds the blob: the cascade's candidates are drawn
        assert row.quality is not None and np.isfinite(row.quality).any()
        assert row.height.shape == SIZE and row.height.max() > 0.03  # the blob stands 5 cm above the table
        np.testing.assert_allclose(row.truth, truth[sid].params[truth[sid].positive])
        assert f"IoU {ious[sid]:.2f}" in row.title


def test_a_peers_rows_have_its_quality_map_and_no_candidates(rects):
    with GraspFile(rects["data"]) as f:
        rows = real.rows(f, [real.scored(rects["peer"] / "predictions.h5")], OPTIONS)
    assert rows and all(r.candidates == [] for r in rows)
    assert all(
        r.quality is not None and r.quality.shape == SIZE and np.isfinite(r.quality).all() for r in rows
    )


@pytest.mark.realdata
@pytest.mark.slow
def test_converted_cornell_samples_get_the_real_image_figure(realdata, tiny, tmp_path):
    data = tmp_path / "cornell.h5"
    plate = ["--background", str(realdata / "cornell/backgrounds/pcdb0002r.png")]
    args = [
        "convert",
        "cornell",
        str(realdata / "cornell"),
        "-o",
        str(data),
        "--quiet",
        "--size",
        *map(str, SIZE),
    ]
    assert data_main([*args, *plate]) == 0
    with GraspFile(data) as f:
        assert real.is_real(f)
    run = _rect(tiny.bundle, data, tmp_path / "cornell-rect", "--detector", "oracle")
    out = tmp_path / "report"
    text = write_report([run], out, OPTIONS).read_text()
    assert "figures/rect-cornell-rect-real.png" in text
    with Image.open(out / "figures" / "rect-cornell-rect-real.png") as image:
        assert image.size == (1040, 1380)
