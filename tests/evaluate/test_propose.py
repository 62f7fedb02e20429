"""`grasp-eval propose`: the header names the bundle's content id, each request line gets one record line."""

from __future__ import annotations

import io
import json
import math
import shutil

from evaluate.cli import main
from evaluate.propose import cache_key, header, serve
from graspdata.format import GraspFile
from train.bundle import Bundle


def run_propose(monkeypatch, capsys, tiny, requests: str, *options: str) -> list[dict]:
    monkeypatch.setattr("sys.stdin", io.StringIO(requests))
    argv = ["propose", "--model", str(tiny.bundle), "--data", str(tiny.data), "--top", "3", *options]
    assert main(argv) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_header_then_one_record_per_request_in_order(monkeypatch, capsys, tiny, one_thread):
    lines = run_propose(monkeypatch, capsys, tiny, "3\n\n0\nx\n99\n", "--detector", "oracle")
    first, *records = lines
    model = Bundle(tiny.bundle).content_id()
    assert first["model"] == model and len(model) == 64 and first["samples"] == 8 and first["top"] == 3
    assert [r.get("sample") for r in records] == [3, 0, None, 99]
    good = records[:2]
    for r in good:
        assert r["model"] == model and r["objects"] == 1  # the oracle: the factory's one object
        assert len(r["grasps"]) == 3 and all(len(g) == 6 for g in r["grasps"])  # one object, three grasps
        assert all(_distinct(a, b) for k, a in enumerate(r["grasps"]) for b in r["grasps"][:k])
        assert len(r["clear"]) == len(r["grasps"]) and len(r["candidates"]) == 1
    assert good[0]["id"] == "test/0003"
    assert "not a sample index" in records[2]["error"] and "no sample 99" in records[3]["error"]


def _distinct(a: list[float], b: list[float]) -> bool:
    """Centres 4 px or angles 15 degrees apart (evaluate.cascade.Cascade.alternatives)."""
    angle = abs(math.degrees(math.remainder(a[2] - b[2], math.pi)))
    return math.hypot(a[0] - b[0], a[1] - b[1]) >= 4 or angle >= 15


def test_the_same_sample_gives_the_same_record(monkeypatch, capsys, tiny, one_thread):
    a = run_propose(monkeypatch, capsys, tiny, "2\n", "--detector", "oracle")[1]
    b = run_propose(monkeypatch, capsys, tiny, "2\n", "--detector", "oracle")[1]
    assert a == b


def test_content_id_follows_the_weights(tiny, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(tiny.bundle, copy)
    assert Bundle(copy).content_id() == Bundle(tiny.bundle).content_id()
    weights = copy / "qnet.safetensors"
    data = bytearray(weights.read_bytes())
    data[-1] ^= 1
    weights.write_bytes(bytes(data))
    assert Bundle(copy).content_id() != Bundle(tiny.bundle).content_id()


def test_a_missing_bundle_is_one_line(monkeypatch, capsys, tmp_path, tiny):
    monkeypatch.setattr("sys.stdin", io.StringIO("0\n"))
    assert main(["propose", "--model", str(tmp_path), "--data", str(tiny.data)]) == 2
    err = capsys.readouterr().err
    assert "not a model bundle" in err and len(err.strip().splitlines()) == 1


def test_the_key_names_everything_that_changes_the_proposals(monkeypatch, capsys, tiny, one_thread):
    first, record = run_propose(monkeypatch, capsys, tiny, "1\n", "--detector", "oracle")
    assert record["key"] == first["key"] and len(record["content"]) == 16
    assert first["options"]["detector"] == "oracle" and first["image_size"] and first["producer"]
    keys = {cache_key(first["model"], 3, first["options"], (64, 64))}
    keys |= {cache_key(first["model"], 4, first["options"], (64, 64))}
    keys |= {cache_key(first["model"], 3, {**first["options"], "detector": "model"}, (64, 64))}
    keys |= {cache_key(first["model"], 3, first["options"], (32, 64)), cache_key("cd" * 32, 3, {}, (64, 64))}
    assert len(keys) == 5


def test_one_sample_failing_is_its_answer_and_the_next_is_served(tiny):
    calls = []

    class Flaky:
        def __call__(self, arrays, top):
            calls.append(top)
            if len(calls) == 1:
                raise RuntimeError("CUDA out of memory\nmore")
            return []

    out = io.StringIO()
    with GraspFile(tiny.data) as data:
        first = header("ab" * 32, "bundle", data, 3, {})
        assert serve(Flaky(), data, ["4\n", "5\n"], out, first, 3) == 2
        ids = data.ids
    _, failed, served = (json.loads(line) for line in out.getvalue().splitlines())
    assert failed == {"sample": 4, "id": ids[4], "error": "RuntimeError: CUDA out of memory"}
    assert served["sample"] == 5 and served["grasps"] == [] and served["key"] == first["key"]
