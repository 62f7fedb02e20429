"""`grasp-eval detection`: the detector's AP in all and per scene kind, on the detector's own input path."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from torch import nn

from evaluate.cli import main as grasp_eval
from evaluate.detection import detection_ap, scene_kind
from evaluate.rectmetric import split_indices
from evaluate.report.runs import DetectionRun, load_run
from evaluate.report.writer import write_report
from graspdata.format import GraspFile, GraspWriter
from tests.evaluate.tinybundles import SIZE, SPLIT
from tests.factories import make_sample
from train.bundle import Bundle
from train.data.detector import DetectorScenes
from train.data.reader import Reader
from train.tasks.detector import DetectorTask

KINDS = ("single", "occluded", "single", "occluded", "cluttered", "single")


def test_scene_kind_reads_the_simulated_id_suffix():
    assert scene_kind("s0-000002-occluded") == "occluded"
    assert scene_kind("s1003-000041-cluttered") == "cluttered"
    assert scene_kind("test/0001") == "other"
    assert scene_kind("pcd0100r-occludedish") == "other"


@pytest.fixture
def kinded(tmp_path):
    """Six samples whose ids end in a scene kind, as simulated captures' do."""
    path = tmp_path / "kinds.h5"
    with GraspWriter(path, SIZE, sources=[{"kind": "test", "root": "mem"}], depth_kind="camera_z",
                     instance_mask_method="test") as w:  # fmt: skip
        for i, kind in enumerate(KINDS):
            sample = dataclasses.replace(make_sample(i, SIZE), id=f"s0-{i:06d}-{kind}")
            w.append(sample.complete())
    return path


class Replay(nn.Module):
    """A stand-in detector: per call, the next image's truth (perfect) or nothing, by the scene kind."""

    def __init__(self, truths: list[dict], perfect: set[str], kinds: tuple[str, ...]):
        super().__init__()
        self.queue = [(t, k in perfect) for t, k in zip(truths, kinds, strict=True)]

    def forward(self, images):
        truth, perfect = self.queue.pop(0)
        n = len(truth["boxes"]) if perfect else 0
        h, w = images[0].shape[-2:]
        masks = truth["masks"][:n, None].float() if n else torch.zeros(0, 1, h, w)
        return [{"boxes": truth["boxes"][:n], "scores": torch.ones(n), "labels": torch.ones(n, dtype=torch.int64),
                 "masks": masks}]  # fmt: skip


def _truths(tiny, path) -> list[dict]:
    config = Bundle(tiny.bundle).config("detector")
    with GraspFile(path) as f:
        scenes = DetectorScenes(Reader([f]), np.array([[0, i] for i in range(len(f))]), config, augment=False)
        return [scenes[(i, 0)][1] for i in range(len(f))]


def test_each_kind_is_scored_on_its_own_images(tiny, kinded, monkeypatch):
    replay = Replay(_truths(tiny, kinded), {"single"}, KINDS)
    monkeypatch.setattr(Bundle, "model", lambda self, name, device="cpu", channels_last=False: replay)
    result = detection_ap(tiny.bundle, [kinded])
    kinds = result["kinds"]
    assert list(kinds) == ["all", "single", "occluded", "cluttered"]
    assert [kinds[k]["images"] for k in kinds] == [6, 3, 2, 1]
    assert kinds["single"]["box_ap50"] == pytest.approx(1.0) and kinds["single"][
        "mask_ap50"
    ] == pytest.approx(1.0)
    assert kinds["occluded"]["box_ap50"] == 0.0 and kinds["cluttered"]["mask_ap50"] == 0.0
    assert kinds["all"]["box_ap50"] == pytest.approx(0.5, abs=0.01)  # half the objects found, at top scores


def test_the_figures_are_the_training_validation_s(tiny):
    """On the same samples the command and the detector task's validation give the same AP."""
    bundle = Bundle(tiny.bundle)
    config = bundle.config("detector")
    result = detection_ap(tiny.bundle, [tiny.data], split=f"{SPLIT}/test")
    with GraspFile(tiny.data) as f:
        rows = np.array([[0, i] for i in split_indices(f, f"{SPLIT}/test")])
        scenes = DetectorScenes(Reader([f]), rows, config, augment=False)
        batches = [tuple(zip(*[scenes[(k, 0)] for k in range(len(rows))], strict=True))]
        with torch.no_grad():
            expected = DetectorTask(config).validate(bundle.model("detector"), batches, "cpu")
    got = result["kinds"]["all"]
    assert got["images"] == len(rows)
    assert {k: got[k] for k in expected} == pytest.approx(expected)
    assert list(result["kinds"]) == ["all", "other"]


def test_cli_writes_json_the_report_reads(tiny, tmp_path, capsys):
    out = tmp_path / "detection.json"
    assert grasp_eval(["detection", "--model", str(tiny.bundle), "--data", str(tiny.data), "--split",
                       f"{SPLIT}/test", "-o", str(out)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "| all |" in printed and "mask AP@0.5" in printed
    result = json.loads(out.read_text())
    assert result["split"] == f"{SPLIT}/test" and result["format"] == "graspkit-detection-ap"
    run = load_run(out)
    assert isinstance(run, DetectionRun)
    report = write_report([out], tmp_path / "report").read_text()
    assert "## Detector AP by scene kind" in report and f"tiny.h5, {SPLIT}/test" in report


def test_a_missing_split_is_one_line(tiny, capsys):
    assert (
        grasp_eval(["detection", "--model", str(tiny.bundle), "--data", str(tiny.data), "--split", "nope/x"])
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nope/x" in err and "tiny.h5" in err
