"""`grasp-eval speed`: the JSON docs/evaluate.md ("Speed") documents, with a peer in the same run. The keys
and their signs only: no timed assertions."""

from __future__ import annotations

import json

import pytest
import torch

from evaluate.cascade import PROPOSALS, STAGES
from evaluate.cli import main
from evaluate.speed import summary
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


def test_the_sampling_baseline_gets_its_own_repeats_and_one_warm_up_call(tiny, capsys):
    argv = ["speed", "--model", str(tiny.bundle), "--data", str(tiny.data), "--images", "1", "--repeats", "3",
            "--warmup", "2", "--sampling-repeats", "2", "--threads", "1", "--json"]  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        patch_blob_detector(mp)
        assert main(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["models"]["cascade"]["calls"] == 3 and r["models"]["cascade[angle=sampling]"]["calls"] == 2
    assert r["sampling_setup"] == {"model": "cascade[angle=sampling]", "warmup": 1, "repeats": 2}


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
    code = main(["speed", "--model", str(tiny.bundle), "--data", str(tiny.data), *SMALLEST, "--no-sampling"])
    printed = capsys.readouterr().out
    assert code == 0
    assert printed.startswith("device cpu, 1 threads, 1 images x 1 repeats after 0 warm-up calls")
    assert "  cascade " in printed and "sampling" not in printed


def test_a_peer_bundle_alone_is_timed_without_the_baseline(tiny, capsys):
    code = main(["speed", "--model", str(tiny.peer), "--data", str(tiny.data), *SMALLEST[:-2], "--json"])
    r = json.loads(capsys.readouterr().out)
    assert code == 0 and list(r["models"]) == ["grconvnet"] and "ynet_vs_sampling" not in r


def test_the_summary_is_the_median_and_the_inter_quartile_range():
    assert summary([1.0, 2.0, 3.0, 4.0, 100.0]) == {"median_ms": 3.0, "iqr_ms": 2.0}
