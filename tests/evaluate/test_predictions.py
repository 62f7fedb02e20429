"""Predictions files: the streaming writer (the producer's rank order, atomic rename) and the checking reader."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from evaluate import predict as predict_mod
from evaluate import predictions as pred_mod
from evaluate.grasps import PlanarGrasp
from evaluate.predict import predict
from evaluate.predictions import FORMAT_NAME, PredictionWriter, read_predictions
from evaluate.rectmetric import score
from graspdata.errors import FormatError, GraspDataError
from graspdata.format import GraspFile
from tests.factories import make_file

ATTRS = {"model": "bundles/cascade", "data": "data/cornell.h5", "split": "image/test", "options": {"top": 5}}


def _rect(cx: float, theta: float = 0.5) -> list[float]:
    return [cx, 40.0, theta, 30.0, 10.0]


def _write(path, samples=None, attrs=ATTRS):
    samples = samples or {"a/1": ([_rect(10), _rect(20), _rect(30)], [0.2, 0.9, 0.5]), "a/2": ([], [])}
    with PredictionWriter(path, attrs) as writer:
        for sample_id, (params, scores) in samples.items():
            writer.add(sample_id, params, scores)
    return path


def test_round_trip_keeps_the_given_rank_order_and_attrs(tmp_path):
    pred = read_predictions(_write(tmp_path / "p.h5"))
    assert pred.sample_id == ["a/1", "a/2"]
    assert pred.offsets.tolist() == [0, 3, 3] and pred.counts.tolist() == [3, 0]
    assert pred.score.tolist() == pytest.approx([0.2, 0.9, 0.5])  # not re-sorted by score
    assert pred.params[:, 0].tolist() == [10, 20, 30]  # each row keeps its score
    assert pred.rank.tolist() == [0, 1, 2] and pred.row_sample.tolist() == [0, 0, 0]
    assert pred.params.dtype == np.float32 and pred.score.dtype == np.float32
    attrs = pred.attrs
    assert attrs["format"] == FORMAT_NAME and attrs["format_version"] == 1
    assert attrs["model"] == "bundles/cascade" and attrs["data"] == "data/cornell.h5"
    assert attrs["split"] == "image/test" and attrs["options"] == {"top": 5}
    assert attrs["producer"].startswith("graspkit ") and attrs["created"].endswith("+00:00")
    params, scores = pred.grasps(1)
    assert params.shape == (0, 5) and scores.shape == (0,)


def test_theta_is_reduced_to_zero_to_pi(tmp_path):
    samples = {"s": ([_rect(1, -0.25), _rect(2, np.pi + 0.5), _rect(3, np.pi - 1e-9)], [0.5, 0.5, 0.5])}
    pred = read_predictions(_write(tmp_path / "p.h5", samples))
    assert pred.params[:, 0].tolist() == [1, 2, 3]
    assert pred.params[:, 2] == pytest.approx([np.pi - 0.25, 0.5, 0.0], abs=1e-6)
    assert (pred.params[:, 2] < np.pi).all()


def test_streams_in_blocks(tmp_path, monkeypatch):
    monkeypatch.setattr(pred_mod, "_FLUSH_EVERY", 2)
    samples = {f"s/{i}": ([_rect(i)] * (i % 3), list(range(i % 3))) for i in range(7)}
    pred = read_predictions(_write(tmp_path / "p.h5", samples))
    assert pred.sample_id == list(samples) and pred.counts.tolist() == [i % 3 for i in range(7)]
    assert pred.params[:, 0].tolist() == [1, 2, 2, 4, 5, 5]


def test_an_exception_leaves_nothing_at_the_path(tmp_path):
    path = tmp_path / "p.h5"
    with pytest.raises(RuntimeError), PredictionWriter(path, ATTRS) as writer:
        writer.add("a/1", [_rect(1)], [1.0])
        raise RuntimeError("model crashed")
    assert list(tmp_path.iterdir()) == []


def test_a_bad_attribute_leaves_nothing_at_the_path(tmp_path):
    with pytest.raises(TypeError):
        PredictionWriter(tmp_path / "p.h5", {"model": None})
    assert list(tmp_path.iterdir()) == []


def test_paths_and_mappings_are_stored_as_text(tmp_path):
    attrs = {"model": tmp_path / "bundle", "data": "d.h5", "options": {"out": tmp_path, "top": 2}}
    pred = read_predictions(_write(tmp_path / "p.h5", attrs=attrs))
    assert pred.attrs["model"] == str(tmp_path / "bundle")
    assert pred.attrs["options"] == {"out": str(tmp_path), "top": 2}


def test_nothing_is_visible_until_close(tmp_path):
    path = tmp_path / "p.h5"
    writer = PredictionWriter(path, ATTRS)
    writer.add("a/1", [_rect(1)], [1.0])
    assert not path.exists() and writer.tmp.exists()
    writer.close()
    assert path.exists() and not writer.tmp.exists() and len(read_predictions(path)) == 1


@pytest.mark.parametrize(
    "sample_id, params, scores, message",
    [
        ("", [_rect(1)], [1.0], "non-empty string"),
        ("a/1", [_rect(1)[:4]], [1.0], r"expected \(K, 5\)"),
        ("a/1", [_rect(1)], [1.0, 2.0], r"expected \(K, 5\)"),
        ("a/1", [[np.nan, 1, 0, 1, 1]], [1.0], "non-finite"),
        ("a/1", [_rect(1)], [np.inf], "non-finite"),
        ("a/1", [[1, 1, 0, -1, 1]], [1.0], "negative opening or jaw"),
    ],
)
def test_writer_refuses_bad_grasps(tmp_path, sample_id, params, scores, message):
    with PredictionWriter(tmp_path / "p.h5", ATTRS) as writer, pytest.raises(ValueError, match=message):
        writer.add(sample_id, params, scores)


def test_writer_refuses_a_repeated_id(tmp_path):
    with PredictionWriter(tmp_path / "p.h5", ATTRS) as writer:
        writer.add("a/1", [_rect(1)], [1.0])
        with pytest.raises(ValueError, match="already added"):
            writer.add("a/1", [_rect(2)], [1.0])


def _edit(path, fn):
    with h5py.File(path, "r+") as h5:
        fn(h5)
    return path


def _replace(name, value):
    def edit(h5):
        del h5["predictions"][name]
        h5["predictions"].create_dataset(name, data=value)

    return edit


def _set_row(name, row, column, value):
    def edit(h5):
        data = h5["predictions"][name][()]
        if column is None:
            data[row] = value
        else:
            data[row, column] = value
        h5["predictions"][name][...] = data

    return edit


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda h5: h5.attrs.__setitem__("format", "other"), "not a predictions file"),
        (
            lambda h5: h5.attrs.__setitem__("format_version", 2),
            "predictions format version 2 is not supported",
        ),
        (lambda h5: h5.__delitem__("predictions/score"), "missing /predictions/score"),
        (
            _replace("params", np.zeros((3, 4), np.float32)),
            r"/predictions/params has shape \(3, 4\); expected \(3, 5\)",
        ),
        (
            _replace("offsets", np.array([0, 2], np.int64)),
            r"/predictions/offsets has shape \(2,\); expected \(3,\)",
        ),
        (
            _replace("offsets", np.array([0, 2, 2], np.int64)),
            "must start at 0, never decrease and end at M=3",
        ),
        (_replace("offsets", np.array([0, 3.0, 3.0])), "offsets has dtype float64"),
        (_replace("sample_id", np.array(["a/1", "a/1"], dtype=object)), "holds 'a/1' twice"),
        (_set_row("params", 1, 0, np.nan), r"params row 1 \(sample 'a/1'\): non-finite params"),
        (_set_row("params", 2, 2, 3.5), r"row 2 \(sample 'a/1'\): theta outside \[0, pi\)"),
        (_set_row("params", 0, 4, -2.0), "a negative opening or jaw"),
        (_set_row("score", 2, None, np.nan), "a non-finite score"),
    ],
)
def test_reader_errors_are_one_line(tmp_path, edit, message):
    path = _edit(_write(tmp_path / "p.h5"), edit)
    with pytest.raises(FormatError, match=message) as info:
        read_predictions(path)
    assert "\n" not in str(info.value) and str(info.value).startswith(str(path))


def test_reader_knows_other_files(tmp_path):
    data = make_file(tmp_path / "data.h5", n=1)
    with pytest.raises(FormatError, match="it is a unified grasp data file: pass it as --data"):
        read_predictions(data)
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(FormatError, match="not an HDF5 file"):
        read_predictions(tmp_path / "text.h5")
    with pytest.raises(GraspDataError, match="no such file"):
        read_predictions(tmp_path / "absent.h5")


def test_files_from_other_programs_are_read_by_their_layout(tmp_path):
    """The layout is the spec: a file written with plain h5py (fixed-width ids, float64, int32) is read."""
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as h5:
        h5.attrs.update(
            {"format": FORMAT_NAME, "format_version": 1, "model": "my-net", "options": "free text"}
        )
        group = h5.create_group("predictions")
        group["sample_id"] = np.array([b"x/1", b"x/2"])
        group["offsets"] = np.array([0, 1, 3], np.int32)
        group["params"] = np.array([_rect(1), _rect(2), _rect(3)], np.float64)
        group["score"] = np.array([0.3, 0.8, 0.1])
    pred = read_predictions(path)
    assert pred.sample_id == ["x/1", "x/2"] and pred.counts.tolist() == [1, 2]
    assert pred.attrs["options"] == "free text" and pred.params.dtype == np.float32


def test_predict_keeps_the_predictors_order_so_top1_is_the_grasp_it_would_execute(tmp_path, monkeypatch):
    data = make_file(tmp_path / "d.h5", n=3)
    with GraspFile(data) as f:
        truths = [f.grasps(i).params[f.grasps(i).positive][0] for i in range(len(f))]

    class ClearFirst:
        name, options = "clear-first", {}

        def __init__(self):
            self.calls = 0

        def __call__(self, arrays: dict, top: int) -> list[PlanarGrasp]:
            """On the first positive (clear, quality 0.2), then 40 px off it (blocked, quality 0.9)."""
            cx, cy, theta, opening, jaw = (float(v) for v in truths[self.calls])
            self.calls += 1
            clear = PlanarGrasp(cx, cy, theta, opening, jaw, 0.6, quality=0.2)
            blocked = PlanarGrasp(cx + 40, cy, theta, opening, jaw, 0.6, quality=0.9)
            return [clear, blocked][:top]

    monkeypatch.setattr(predict_mod, "check_size", lambda model, data: None)  # no bundle behind it
    with GraspFile(data) as f:
        pred = read_predictions(predict(ClearFirst(), "clear-first", f, tmp_path / "p.h5", progress=False))
        top1 = pred.params[pred.offsets[:-1]]
        assert top1[:, 0].tolist() == pytest.approx([t[0] for t in truths])
        assert pred.score.tolist() == pytest.approx([0.2, 0.9] * 3)
        assert score(pred, f, top=1)["accuracy"] == 1.0


def _warned_copy(source, net: str, folder):
    """A copy of a bundle whose network `net` ended its training with a warning."""
    import json
    import shutil

    bundle = folder / "bundle"
    shutil.copytree(source, bundle)
    record = json.loads((bundle / "bundle.json").read_text())
    record["networks"][net]["summary"]["warning"] = "its quality map barely depends on its input"
    (bundle / "bundle.json").write_text(json.dumps(record))
    return bundle


def _warning(bundle, net: str = "qnet") -> str:
    return f"grasp-eval: warning: {bundle}: the training of its {net} ended with: its quality map barely depends on its input\n"


def test_a_bundle_whose_training_ended_with_a_warning_is_named_once_a_process(tiny, tmp_path, capsys):
    from evaluate.models import load_predictor

    bundle = _warned_copy(tiny.bundle, "qnet", tmp_path)
    load_predictor(tiny.bundle)  # nothing to say
    load_predictor(bundle)
    load_predictor(tmp_path / ".." / tmp_path.name / "bundle")  # the same bundle, spelled another way
    assert capsys.readouterr().err == _warning(bundle)


def test_detect_names_a_warned_bundle_before_it_reads_the_images(tiny, tmp_path, capsys):
    from evaluate.cli import main

    bundle = _warned_copy(tiny.bundle, "qnet", tmp_path)
    missing = str(tmp_path / "missing.png")
    assert (
        main(
            [
                "detect",
                "--model",
                str(bundle),
                "--rgb",
                missing,
                "--depth",
                missing,
                "-o",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    assert capsys.readouterr().err.startswith(_warning(bundle))


@pytest.mark.slow
def test_the_simulated_trials_name_a_warned_peer_once_however_many_workers(tiny, tmp_path, capfd):
    from evaluate.cli import main

    peer = _warned_copy(tiny.peer, "grconvnet", tmp_path)
    args = ["sim", "--methods", "random", "--peer", str(peer), "--kind", "single", "--scenes", "2", "--quiet"]
    assert main([*args, "--workers", "2", "-o", str(tmp_path / "run")]) == 0
    assert (
        capfd.readouterr().err.count(_warning(peer, "grconvnet")) == 1
    )  # the main process's, not each worker's
