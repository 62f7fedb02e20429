"""The rectangle metric: hand-made predictions against hand-made ground truth with known answers, the CLI,
the Wilson interval, the vectorised exact IoU, and agreement with GG-CNN's way of counting IoU."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from skimage.draw import polygon

from evaluate.cli import main
from evaluate.predictions import PredictionWriter, read_predictions
from evaluate.rectiou import batch_polygon_iou, iou_upper_bound, pixel_iou_upper_bound
from evaluate.rectmetric import Truth, correct, score, score_files
from evaluate.stats import wilson_interval
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, GraspWriter
from graspdata.geometry import params_to_corners, polygon_iou, raster_iou, rect_match
from graspdata.sample import Grasps, Sample

SIZE = (128, 160)
RECT = (60.0, 60.0, 30.0, 20.0)  # cx, cy, opening, jaw of the hand-made rectangles


def rect(
    theta_deg: float, cx: float = RECT[0], cy: float = RECT[1], opening=RECT[2], jaw=RECT[3]
) -> list[float]:
    return [cx, cy, np.deg2rad(theta_deg), opening, jaw]


def make_data(path, samples, splits=None):
    """samples: (id, object_id, positive rects, negative rects) -> a unified file of SIZE."""
    with GraspWriter(path, SIZE, depth_kind="camera_z") as writer:
        for sample_id, object_id, pos, neg in samples:
            params = np.asarray([*pos, *neg], np.float64).reshape(-1, 5)
            positive = np.arange(len(params)) < len(pos)
            rgb = np.zeros((*SIZE, 3), np.uint8)
            depth = np.full(SIZE, 0.5, np.float32)
            sample = Sample(sample_id, rgb, depth, Grasps.from_params(params, positive), object_id=object_id)
            writer.append(sample.complete())
        for name, parts in (splits or {}).items():
            writer.add_split(name, parts)
    return path


def make_predictions(path, predictions, split=""):
    """predictions: id -> list of (rect, score)."""
    with PredictionWriter(path, {"model": "hand-made", "data": "gt.h5", "split": split}) as writer:
        for sample_id, ranked in predictions.items():
            writer.add(sample_id, [r for r, _ in ranked], [s for _, s in ranked])
    return path


def run(tmp_path, samples, predictions, **kwargs):
    data = make_data(tmp_path / "gt.h5", samples, kwargs.pop("splits", None))
    pred = make_predictions(tmp_path / "pred.h5", predictions, kwargs.pop("pred_split", ""))
    return score_files(pred, data, **kwargs)


def one(tmp_path, truth, prediction, iou="exact"):
    """Whether a single prediction is correct against one positive rectangle."""
    summary = run(tmp_path, [("t/0", "o", [truth], [])], {"t/0": [(prediction, 1.0)]}, iou=iou)
    return summary["correct"] == 1


@pytest.mark.parametrize(
    "truth_deg, pred_deg, expected",
    [
        (10, 40, True),  # 30 degrees exactly: correct
        (10, 40.5, False),  # 30.5: not
        (10, -20, True),  # the other way round, as stored after reduction to [0, 180)
        (10, 339.5, False),
        (179, 1, True),  # the wrap: 179 and 1 differ by 2 degrees
        (1, 179, True),
        (179, 29, True),  # 30 across the wrap
        (179, 29.5, False),
        (1, 151, True),
        (1, 150.5, False),
    ],
)
def test_angle_boundary_and_wrap(tmp_path, truth_deg, pred_deg, expected):
    truth, pred = rect(truth_deg), rect(pred_deg)
    assert polygon_iou(*params_to_corners(np.array([truth, pred]))) > 0.5  # the overlap is not what decides
    assert one(tmp_path, truth, pred) is expected


def test_iou_boundary_is_strict(tmp_path):
    """Two 20 x 20 squares 12 px apart overlap 8 x 20: IoU 160 / 640 = 0.25 exactly, which is not > 0.25."""
    truth = rect(0, 50, 50, 20, 20)
    at, above = rect(0, 62, 50, 20, 20), rect(0, 61.9, 50, 20, 20)
    assert polygon_iou(*params_to_corners(np.array([truth, at]))) == pytest.approx(0.25, abs=1e-12)
    assert polygon_iou(*params_to_corners(np.array([truth, above]))) > 0.25
    assert not one(tmp_path, truth, at)
    assert one(tmp_path, truth, above)


def gg_cnn_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU as GG-CNN's GraspRectangle.iou counts it: both polygons drawn by skimage.draw.polygon (rows, cols)."""
    rr1, cc1 = polygon(a[:, 1], a[:, 0])
    rr2, cc2 = polygon(b[:, 1], b[:, 0])
    try:
        r_max = max(rr1.max(), rr2.max()) + 1
        c_max = max(cc1.max(), cc2.max()) + 1
    except ValueError:
        return 0.0
    canvas = np.zeros((r_max, c_max))
    canvas[rr1, cc1] += 1
    canvas[rr2, cc2] += 1
    union = np.sum(canvas > 0)
    return 0.0 if union == 0 else float(np.sum(canvas == 2) / union)


def test_legacy_iou_counts_pixels(tmp_path):
    """At IoU 0.25 exactly, pixel counting (the boundary pixels drawn) gives 9 x 21 / 693 > 0.25: a hit."""
    truth, pred = rect(0, 50, 50, 20, 20), rect(0, 62, 50, 20, 20)
    corners = params_to_corners(np.array([truth, pred]))
    assert gg_cnn_iou(*corners) == pytest.approx(189 / 693)
    assert not one(tmp_path, truth, pred, iou="exact")
    assert one(tmp_path, truth, pred, iou="legacy")


def random_rects(rng, n, centre=(60, 60), spread=15):
    return np.column_stack(
        [
            rng.uniform(centre[0] - spread, centre[0] + spread, n),
            rng.uniform(centre[1] - spread, centre[1] + spread, n),
            rng.uniform(0, np.pi, n),
            rng.uniform(4, 50, n),
            rng.uniform(2, 25, n),
        ]
    ).astype(np.float32)


def test_legacy_iou_agrees_with_gg_cnn():
    """Peer-style check: raster_iou (what --legacy-iou uses) equals GG-CNN's skimage count on random pairs."""
    rng = np.random.default_rng(7)
    a = params_to_corners(random_rects(rng, 400))
    b = params_to_corners(random_rects(rng, 400))
    ours = np.array([raster_iou(x, y) for x, y in zip(a, b, strict=True)])
    theirs = np.array([gg_cnn_iou(x, y) for x, y in zip(a, b, strict=True)])
    assert (theirs > 0).mean() > 0.5  # most pairs overlap, so the comparison says something
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


def gg_cnn_correct(pred: np.ndarray, truths: np.ndarray) -> bool:
    """GG-CNN's calculate_iou_match for one prediction: the angle test as they write it, then max IoU > 0.25."""
    best = 0.0
    pc = params_to_corners(pred)[0]
    for t, tc in zip(truths, params_to_corners(truths), strict=True):
        if abs((pred[2] - t[2] + np.pi / 2) % np.pi - np.pi / 2) > np.pi / 6:
            continue
        best = max(best, gg_cnn_iou(pc, tc))
    return best > 0.25


def truth_table(groups: list[np.ndarray]) -> Truth:
    count = np.array([len(g) for g in groups])
    return Truth(np.concatenate(groups).astype(np.float64), np.cumsum(count) - count, count)


def near(rng, groups: list[np.ndarray], sample: np.ndarray) -> np.ndarray:
    """A prediction per sample index: one of its truths moved, turned and resized at random."""
    pred = np.stack([groups[s][rng.integers(len(groups[s]))] for s in sample]).astype(np.float64)
    pred[:, :2] += rng.normal(0, 6, (len(pred), 2))
    pred[:, 2] = (pred[:, 2] + rng.normal(0, 0.5, len(pred))) % np.pi
    pred[:, 3:] *= rng.uniform(0.5, 1.5, (len(pred), 2))
    return pred.astype(np.float32)


def test_metric_agrees_with_rect_match_and_gg_cnn():
    """Vectorised scoring equals graspdata.geometry.rect_match per prediction, and the legacy variant
    equals GG-CNN's evaluation, on random predictions against random positive sets."""
    rng = np.random.default_rng(3)
    groups = [random_rects(rng, int(k)) for k in rng.integers(1, 12, 40)]
    truth = truth_table(groups)
    sample = np.repeat(np.arange(40), 6)
    pred = near(rng, groups, sample)
    exact = correct(sample, pred, truth, "exact")
    legacy = correct(sample, pred, truth, "legacy")
    assert 0.2 < exact.mean() < 0.8  # both outcomes occur
    for i, s in enumerate(sample):
        assert exact[i] == rect_match(pred[i], groups[s], iou="polygon")
        assert legacy[i] == rect_match(pred[i], groups[s], iou="raster") == gg_cnn_correct(pred[i], groups[s])


def test_blocks_do_not_change_the_answer(monkeypatch):
    import evaluate.rectmetric as rectmetric

    rng = np.random.default_rng(5)
    truth = truth_table([random_rects(rng, 9) for _ in range(30)])
    sample = np.repeat(np.arange(30), 3)
    pred = random_rects(rng, len(sample))
    whole = correct(sample, pred, truth)
    monkeypatch.setattr(rectmetric, "_PAIRS", 7)
    np.testing.assert_array_equal(correct(sample, pred, truth), whole)


def test_batch_polygon_iou_equals_polygon_iou():
    rng = np.random.default_rng(11)
    a, b = random_rects(rng, 500), random_rects(rng, 500)
    a[:50, 4] = 0  # zero-width rectangles have IoU 0
    # rectangles on a grid: shared and collinear edges, nested ones, identical ones
    grid = np.column_stack(
        [
            rng.integers(0, 4, (2, 300)).T.reshape(-1) * 5.0 + 40,
            rng.integers(0, 4, 600) * 5.0 + 40,
            rng.choice([0, np.pi / 2], 600),
            rng.integers(1, 4, 600) * 10.0,
            rng.integers(1, 4, 600) * 10.0,
        ]
    )
    a, b = np.concatenate([a, grid[:300]]), np.concatenate([b, grid[300:]])
    ca, cb = params_to_corners(a), params_to_corners(b)
    expected = np.array([polygon_iou(x, y) for x, y in zip(ca, cb, strict=True)])
    assert (expected == 0).any() and (expected == 1).any() and ((expected > 0) & (expected < 1)).mean() > 0.3
    np.testing.assert_allclose(batch_polygon_iou(ca, cb), expected, atol=1e-9)
    np.testing.assert_allclose(batch_polygon_iou(ca[:, ::-1], cb), expected, atol=1e-9)  # either orientation


def test_iou_upper_bounds_hold():
    """The bounds that let the scorer skip pairs never fall below the IoU they stand for."""
    rng = np.random.default_rng(13)
    a, b = random_rects(rng, 3000, centre=(20, 20)), random_rects(rng, 3000, centre=(20, 20))
    a[:300, 3:] = rng.uniform(0, 3, (300, 2))  # tiny ones, where pixel counts and areas differ most
    ca, cb = params_to_corners(a), params_to_corners(b)
    exact = batch_polygon_iou(ca, cb)
    pixels = np.array([raster_iou(x, y) for x, y in zip(ca, cb, strict=True)])
    bound, pixel_bound = iou_upper_bound(a, b), pixel_iou_upper_bound(a, b)
    assert (exact <= bound + 1e-12).all() and (pixels <= pixel_bound + 1e-12).all()
    assert (bound <= 0.25).mean() > 0.3 and ((pixel_bound <= 0.25) & (pixel_bound < 1)).mean() > 0.1


def test_only_positive_rectangles_count(tmp_path):
    samples = [
        ("s/neg-only", "o1", [], [rect(0)]),  # a perfect match with a negative: not scored at all
        ("s/neg-match", "o1", [rect(90, 20, 20)], [rect(0)]),  # matches the negative only: a miss
        ("s/pos", "o2", [rect(0)], [rect(90)]),
    ]
    predictions = {sid: [(rect(0), 1.0)] for sid, *_ in samples}
    summary = run(tmp_path, samples, predictions)
    assert (summary["correct"], summary["scored"], summary["samples"]) == (1, 2, 3)
    assert summary["without_positive"] == 1 and summary["without_positive_ids"] == ["s/neg-only"]
    assert summary["accuracy"] == 0.5
    o1 = summary["per_object"]["o1"]
    assert (o1["correct"], o1["scored"], o1["accuracy"], o1["without_positive"], o1["missing"]) == (
        0,
        1,
        0,
        1,
        0,
    )
    assert o1["ci"] == pytest.approx(list(wilson_interval(0, 1)))


def test_top_k(tmp_path):
    samples = [("s/0", "o", [rect(0)], []), ("s/1", "o", [rect(0)], [])]
    predictions = {
        "s/0": [(rect(90), 0.9), (rect(0), 0.5), (rect(0), 0.1)],  # ranked second is right
        "s/1": [(rect(90), 0.9), (rect(90), 0.8), (rect(0), 0.7)],  # ranked third is right
    }
    assert [run(tmp_path, samples, predictions, top=k)["correct"] for k in (1, 2, 3, 10)] == [0, 1, 2, 2]
    assert run(tmp_path, samples, predictions, top=2)["top"] == 2


def test_missing_and_empty_predictions_are_misses(tmp_path):
    samples = [("s/0", "o", [rect(0)], []), ("s/1", "o", [rect(0)], []), ("s/2", "o", [rect(0)], [])]
    summary = run(tmp_path, samples, {"s/0": [(rect(0), 1.0)], "s/1": []})
    assert (summary["correct"], summary["scored"]) == (1, 3)
    assert summary["missing"] == 1 and summary["missing_ids"] == ["s/2"] and summary["empty"] == 1
    assert summary["per_source"]["s"]["missing"] == 1


def test_unknown_ids_are_one_line_errors(tmp_path):
    with pytest.raises(GraspDataError, match=r"2 predicted sample id\(s\) are not in .*gt.h5, e.g. 'x/1'"):
        run(tmp_path, [("s/0", "o", [rect(0)], [])], {"s/0": [], "x/1": [], "x/2": []})


SPLIT_SAMPLES = [
    (f"{src}/{i}", f"o{i % 2}", [rect(0)], []) for src in ("cornell", "jacquard") for i in range(3)
]
SPLITS = {"image-seed0": {"train": np.array([0, 1, 3, 4]), "test": np.array([2, 5])}}


def test_split_restricts_the_samples_and_groups_by_source_and_object(tmp_path):
    predictions = {sid: [(rect(0 if sid != "jacquard/2" else 90), 1.0)] for sid, *_ in SPLIT_SAMPLES}
    everything = run(tmp_path, SPLIT_SAMPLES, predictions, splits=SPLITS)
    assert (everything["correct"], everything["scored"], everything["split"]) == (5, 6, None)
    summary = run(tmp_path, SPLIT_SAMPLES, predictions, splits=SPLITS, split="image-seed0/test")
    assert (summary["correct"], summary["scored"], summary["outside_split"]) == (1, 2, 4)
    assert summary["split"] == "image-seed0/test" and summary["split_from"] == "option"
    assert {k: (v["correct"], v["scored"]) for k, v in summary["per_source"].items()} == {
        "cornell": (1, 1),
        "jacquard": (0, 1),
    }
    assert {k: (v["correct"], v["scored"]) for k, v in summary["per_object"].items()} == {"o0": (1, 2)}


def test_the_predictions_split_is_the_default(tmp_path):
    predictions = {"cornell/2": [(rect(0), 1.0)]}
    summary = run(tmp_path, SPLIT_SAMPLES, predictions, splits=SPLITS, pred_split="image-seed0/test")
    assert summary["split_from"] == "predictions" and (summary["correct"], summary["scored"]) == (1, 2)
    assert summary["missing_ids"] == ["jacquard/2"]


@pytest.mark.parametrize(
    "split, message",
    [
        (
            "image-seed0/val",
            r"no split 'image-seed0/val' in the file \(it has: image-seed0/test, image-seed0/train\)",
        ),
        ("test", "--split must be NAME/PART"),
    ],
)
def test_absent_splits_are_one_line_errors(tmp_path, split, message):
    with pytest.raises(GraspDataError, match=message):
        run(tmp_path, SPLIT_SAMPLES, {}, splits=SPLITS, split=split)


def test_score_takes_open_files(tmp_path):
    data = make_data(tmp_path / "gt.h5", SPLIT_SAMPLES[:1])
    pred = read_predictions(make_predictions(tmp_path / "p.h5", {"cornell/0": [(rect(5), 1.0)]}))
    with GraspFile(data) as f:
        assert score(pred, f)["accuracy"] == 1.0
    with pytest.raises(ValueError, match="top must be >= 1"), GraspFile(data) as f:
        score(pred, f, top=0)


def test_wilson_interval_known_values():
    # Newcombe (1998), Statistics in Medicine 17:857, Table I: 81/263 -> 0.2553 to 0.3662
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=5e-5)
    lo, hi = wilson_interval(0, 10)
    assert lo == pytest.approx(0, abs=1e-15) and hi == pytest.approx(
        0.2775, abs=5e-5
    )  # k = 0 still has a width
    assert wilson_interval(10, 10)[1] == 1 and wilson_interval(10, 10)[0] == pytest.approx(
        1 - 0.2775, abs=5e-5
    )
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_wilson_interval_matches_scipy():
    stats = pytest.importorskip("scipy.stats")
    for k, n in ((0, 1), (1, 2), (7, 9), (81, 263), (880, 885), (4999, 54000)):
        for confidence in (0.9, 0.95, 0.99):
            ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
            assert wilson_interval(k, n, confidence) == pytest.approx((ci.low, ci.high), abs=1e-12)


def cli(capsys, *args):
    code = main(["score", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_json_and_table(tmp_path, capsys):
    data = make_data(tmp_path / "gt.h5", SPLIT_SAMPLES, SPLITS)
    predictions = {sid: [(rect(0 if sid != "jacquard/2" else 90), 1.0)] for sid, *_ in SPLIT_SAMPLES[:5]}
    pred = make_predictions(tmp_path / "p.h5", predictions)
    code, out, err = cli(capsys, pred, "--data", data, "--json", "--legacy-iou", "--top", 3)
    summary = json.loads(out)
    assert code == 0 and err == ""
    assert {k: summary[k] for k in ("accuracy", "correct", "scored", "without_positive", "top", "iou")} == {
        "accuracy": 5 / 6,
        "correct": 5,
        "scored": 6,
        "without_positive": 0,
        "top": 3,
        "iou": "legacy",
    }
    assert summary["ci"] == pytest.approx(list(wilson_interval(5, 6)))
    assert set(summary["per_source"]) == {"cornell", "jacquard"} and set(summary["per_object"]) == {
        "o0",
        "o1",
    }
    code, out, err = cli(capsys, pred, "--data", data, "--split", "image-seed0/test")
    assert code == 0 and err == ""
    assert "overall" in out and "per source" in out and "per object" in out and "95% CI (Wilson)" in out
    assert "image-seed0/test" in out and "exact polygon IoU" in out
    assert "counted as misses: 1 sample(s) with no predictions" in out


@pytest.mark.parametrize(
    "make_args, message",
    [
        (lambda d, p: [p, "--data", d, "--split", "nope/test"], "no split 'nope/test'"),
        (lambda d, p: [d, "--data", d], "not a predictions file"),
        (lambda d, p: [p, "--data", p], "not a unified grasp file"),
        (lambda d, p: [p.with_name("absent.h5"), "--data", d], "absent.h5: no such file"),
    ],
)
def test_cli_errors_exit_2_with_one_line(tmp_path, capsys, make_args, message):
    data = make_data(tmp_path / "gt.h5", SPLIT_SAMPLES)
    pred = make_predictions(tmp_path / "p.h5", {"cornell/0": []})
    code, out, err = cli(capsys, *make_args(data, pred))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err and err.startswith("grasp-eval: error: ")


def test_cli_unknown_ids_exit_2(tmp_path, capsys):
    data = make_data(tmp_path / "gt.h5", SPLIT_SAMPLES)
    pred = make_predictions(tmp_path / "p.h5", {"elsewhere/0": []})
    code, out, err = cli(capsys, pred, "--data", data)
    assert code == 2 and out == "" and "not in" in err and err.count("\n") == 1


def test_cli_refuses_top_zero(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["score", "p.h5", "--data", "d.h5", "--top", "0"])
    assert info.value.code == 2 and "must be >= 1" in capsys.readouterr().err


@pytest.fixture(scope="module")
def cornell(realdata, tmp_path_factory):
    from graspdata.cli import main as graspdata_main

    out = tmp_path_factory.mktemp("cornell") / "cornell.h5"
    assert graspdata_main(["convert", "cornell", str(realdata / "cornell"), "-o", str(out), "--quiet"]) == 0
    assert graspdata_main(["split", str(out), "--kind", "image", "--folds", "2", "--seed", "0"]) == 0
    return out


@pytest.mark.realdata
def test_real_cornell_scores_its_own_labels_right_and_turned_labels_wrong(cornell, tmp_path, capsys):
    with GraspFile(cornell) as f:
        labels = {sample_id: f.grasps(i) for i, sample_id in enumerate(f.ids)}
    own = {sid: [(p, 1.0)] for sid, g in labels.items() if g.positive.any() for p in g.params[g.positive][:1]}
    turned = {
        sid: [(p + np.array([0, 0, np.pi / 2, 0, 0]), 1.0) for p, _ in ranked] for sid, ranked in own.items()
    }
    for predictions, expected in ((own, 1.0), (turned, 0.0)):
        pred = make_predictions(tmp_path / "p.h5", predictions)
        for flag in ([], ["--legacy-iou"]):
            code, out, _ = cli(
                capsys, pred, "--data", cornell, "--json", "--split", "image-2fold-seed0/fold1", *flag
            )
            summary = json.loads(out)
            assert code == 0 and summary["accuracy"] == expected and summary["scored"] == 10
            assert set(summary["per_source"]) == {"cornell"} and summary["outside_split"] == 10
