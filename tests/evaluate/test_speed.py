"""`grasp-eval speed`: the JSON docs/evaluate.md ("Speed") documents, with a peer in the same run. The keys
and their signs only: no timed assertions."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch

from evaluate import speed
from evaluate.cascade import PROPOSALS, STAGES
from evaluate.cli import main
from tests.evaluate.tinybundles import patch_blob_detector
from train.bundle import Bundle

pytestmark = pytest.mark.usefixtures("one_thread", "blob_detector")

SMALLEST = ["--images", "1", "--repeats", "1", "--warmup", "0", "--threads", "1"]


def _timing(entry: dict) -> None:
    assert set(entry) == {"median_ms", "iqr_ms"} and entry["median_ms"] > 0 and entry["iqr_ms"] >= 0


@pytest.fixture(scope="module")
def result(tiny, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("speed") / "nested" / "speed.json"
    argv = ["speed", "--model", tiny.bundle, "--data", tiny.data, *SMALLEST, "--peer", tiny.peer, "-o", out]
    before = torch.get_num_threads()
    with pytest.MonkeyPatch.context() as mp:
        patch_blob_detector(mp)
        assert main([str(a) for a in argv]) == 0
    torch.set_num_threads(before)  # --threads sets torch's for the process
    return json.loads(out.read_text())


def test_the_result_names_its_setup(result, tiny):
    r = result
    assert r["device"] == "cpu" and r["threads"] == 1
    assert (r["images"], r["repeats"], r["warmup"]) == (1, 1, 0)
    assert r["sampling_setup"] == {"model": "cascade[angle=sampling]", "warmup": 0, "repeats": 1}
    config = Bundle(tiny.bundle).config("detector")
    assert r["proposals"] == [0, PROPOSALS]  # the options: the bundle's own, then the second look's
    assert r["first_look"] == [config.rpn_pre_nms_top_n_test, config.rpn_post_nms_top_n_test]  # what 0 kept


def test_every_model_has_its_stages_total_and_frames_per_second(result):
    r = result
    assert list(r["models"]) == ["cascade", "cascade[angle=sampling]", "grconvnet"]
    for name, m in r["models"].items():
        assert m["calls"] == 1
        _timing(m["total"])
        assert m["fps"] == pytest.approx(1000 / m["total"]["median_ms"])
        for entry in m["stages"].values():
            _timing(entry)
        expected = set(STAGES) if name.startswith("cascade") else {"preprocess", "network", "postprocess"}
        assert set(m["stages"]) == expected


def test_the_sampling_baseline_gets_the_same_warm_up_and_its_own_passes(tiny, capsys, monkeypatch):
    timed = {}

    def recording(predictor, images, warmup, repeats):
        timed[predictor.name] = (len(images), warmup, repeats)
        return real(predictor, images, warmup, repeats)

    real = speed.time_model
    monkeypatch.setattr(speed, "time_model", recording)
    patch_blob_detector(monkeypatch)
    argv = ["speed", "--model", str(tiny.bundle), "--data", str(tiny.data), "--images", "2", "--repeats", "3",
            "--warmup", "2", "--sampling-repeats", "1", "--threads", "1", "--peer", str(tiny.peer), "--json"]  # fmt: skip
    assert main(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert timed == {"cascade": (2, 2, 3), "cascade[angle=sampling]": (2, 2, 1), "grconvnet": (2, 2, 3)}
    calls = {name: m["calls"] for name, m in r["models"].items()}
    assert calls == {"cascade": 6, "cascade[angle=sampling]": 2, "grconvnet": 6}  # passes x images
    assert r["sampling_setup"] == {"model": "cascade[angle=sampling]", "warmup": 2, "repeats": 1}
    assert speed.setup(r) == "2 images x 3 repeats after 2 warm-up calls (the sampling baseline: 1 pass)"


class Counting:
    """A stand-in predictor that records which image each call got."""

    def __init__(self):
        self.seen = []
        self.peer = SimpleNamespace(watch=SimpleNamespace(ms={"network": 1.0}))

    def __call__(self, arrays, count):
        self.seen.append(arrays["id"])


def test_time_model_cycles_its_warm_up_through_the_images_and_times_every_pass():
    predictor, images = Counting(), [{"id": 0}, {"id": 1}]
    result = speed.time_model(predictor, images, warmup=3, repeats=2)
    assert predictor.seen == [0, 1, 0, 0, 1, 0, 1]  # three untimed, then two passes
    assert result["calls"] == 4 and result["stages"]["network"]["median_ms"] == 1.0


def test_the_setup_names_the_baselines_passes_only_where_they_differ():
    base = {"images": 4, "repeats": 3, "warmup": 4}
    assert speed.setup(base) == "4 images x 3 repeats after 4 warm-up calls"
    same = {**base, "sampling_setup": {"model": "m", "warmup": 4, "repeats": 3}}
    assert speed.setup(same) == "4 images x 3 repeats after 4 warm-up calls"
    two = {**base, "sampling_setup": {"model": "m", "warmup": 4, "repeats": 2}}
    assert speed.setup(two).endswith("(the sampling baseline: 2 passes)")


@pytest.mark.parametrize("flag, value", [("--repeats", "0"), ("--sampling-repeats", "0"), ("--images", "0"),
                                         ("--warmup", "-1")])  # fmt: skip
def test_counts_that_time_nothing_get_one_line(tiny, capsys, flag, value):
    argv = ["speed", "--model", str(tiny.bundle), "--data", str(tiny.data), *SMALLEST, flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"grasp-eval: error: {flag} must be at least {0 if flag == '--warmup' else 1}, not {value}"


def test_ynet_is_compared_with_the_sampling_baseline_of_the_same_run(result):
    r = result
    v = r["ynet_vs_sampling"]
    assert v["ynet_ms"] == r["models"]["cascade"]["stages"]["ynet"]["median_ms"]
    assert v["sampling_ms"] == r["models"]["cascade[angle=sampling]"]["stages"]["ynet"]["median_ms"]
    assert v["ratio"] == pytest.approx(v["sampling_ms"] / v["ynet_ms"]) and v["ratio"] > 0


def test_no_sampling_leaves_the_baseline_out_and_prints_a_table(tiny, capsys):
    argv = ["speed", "--model", str(tiny.bundle), "--data", str(tiny.data), *SMALLEST, "--no-sampling"]
    assert main([*argv, "--json"]) == 0
    assert "sampling_setup" not in json.loads(capsys.readouterr().out)
    code = main(argv)
    printed = capsys.readouterr().out
    assert code == 0
    assert printed.startswith("device cpu, 1 threads, 1 images x 1 repeats after 0 warm-up calls")
    assert "  cascade " in printed and "sampling" not in printed


def test_a_peer_bundle_alone_is_timed_without_the_baseline(tiny, capsys):
    code = main(["speed", "--model", str(tiny.peer), "--data", str(tiny.data), *SMALLEST[:-2], "--json"])
    r = json.loads(capsys.readouterr().out)
    assert code == 0 and list(r["models"]) == ["grconvnet"] and "ynet_vs_sampling" not in r
    assert "sampling_setup" not in r


def test_the_summary_is_the_median_and_the_inter_quartile_range():
    assert speed.summary([1.0, 2.0, 3.0, 4.0, 100.0]) == {"median_ms": 3.0, "iqr_ms": 2.0}
