"""`grasp-eval detector-ap`: the detector's AP in all and per scene kind, on the detector's own input path."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from torch import nn

from evaluate.cascade import proposal_keys
from evaluate.cli import main as grasp_eval
from evaluate.detector_ap import detector_ap, matched, scene_kind
from evaluate.report.detector_ap import headline, table
from evaluate.report.runs import DetectorAPRun, load_run
from evaluate.report.writer import write_report
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, GraspWriter
from tests.evaluate.tinybundles import SIZE, SPLIT
from tests.factories import make_file, make_sample
from train.bundle import Bundle
from train.data.detector import DetectorScenes
from train.data.reader import Reader

KINDS = ("single", "occluded", "single", "occluded", "cluttered", "single")


def test_scene_kind_reads_the_capture_scene_folder():
    assert scene_kind("s0-000002-occluded") == "occluded"
    assert scene_kind("s1004-000041-cluttered") == "cluttered"
    assert scene_kind("sim/s0-000002-occluded/r005") == "occluded"  # an expanded file's id
    assert scene_kind("test/0001") == "other"
    assert scene_kind("pcd0100r-occluded2") == "other"


def _write(path, kinds, first=0, empty=()):
    """Samples whose ids name a scene kind, as simulated captures' do; `empty` ones without an object."""
    with GraspWriter(path, SIZE, sources=[{"kind": "test", "root": "mem"}], depth_kind="camera_z",
                     instance_mask_method="test") as w:  # fmt: skip
        for i, kind in enumerate(kinds, first):
            sample = make_sample(i, SIZE)
            mask = np.zeros_like(sample.instance_mask) if i in empty else sample.instance_mask
            w.append(dataclasses.replace(sample, id=f"s0-{i:06d}-{kind}", instance_mask=mask).complete())
    return path


class Replay(nn.Module):
    """A stand-in detector: per call, records its input and returns the next image's truth (for the kinds in
    `perfect`) or nothing."""

    def __init__(self, truths: list[tuple[dict, str]], perfect: set[str]):
        super().__init__()
        self.queue, self.perfect, self.seen = list(truths), perfect, []

    def forward(self, images):
        self.seen.append(images[0])
        truth, kind = self.queue.pop(0)
        n = len(truth["boxes"]) if kind in self.perfect else 0
        h, w = images[0].shape[-2:]
        masks = truth["masks"][:n, None].float() if n else torch.zeros(0, 1, h, w)
        return [{"boxes": truth["boxes"][:n], "scores": torch.ones(n), "labels": torch.ones(n, dtype=torch.int64),
                 "masks": masks}]  # fmt: skip


def _items(tiny, paths) -> list[tuple[torch.Tensor, dict]]:
    """Every sample's (image, target) as the detector's training validation makes them."""
    config = Bundle(tiny.bundle).config("detector")
    files = [GraspFile(p) for p in paths]
    rows = np.array([[f, i] for f, g in enumerate(files) for i in range(len(g))])
    scenes = DetectorScenes(Reader(files), rows, config, augment=False)
    return [scenes[(k, 0)] for k in range(len(rows))]


def _replaying(monkeypatch, tiny, paths, kinds, perfect) -> Replay:
    items = _items(tiny, paths)
    replay = Replay([(target, kind) for (_, target), kind in zip(items, kinds, strict=True)], perfect)

    def model(self, name, device="cpu", channels_last=False, inference=None):
        replay.inference = inference  # the config keys the detector was built with at inference
        return replay

    monkeypatch.setattr(Bundle, "model", model)
    return replay


def test_each_kind_is_scored_on_its_own_images_of_every_file(tiny, tmp_path, monkeypatch):
    a = _write(tmp_path / "a.h5", KINDS[:3])
    b = _write(tmp_path / "b.h5", KINDS[3:], first=3)
    replay = _replaying(monkeypatch, tiny, [a, b], KINDS, {"single"})
    result = detector_ap(tiny.bundle, [a, b])
    assert (
        replay.inference == {} and result["proposals"] == 0
    )  # the bundle's own, as the cascade's first look
    kinds = result["kinds"]
    assert list(kinds) == ["all", "single", "occluded", "cluttered"]
    assert [kinds[k]["images"] for k in kinds] == [6, 3, 2, 1]
    assert kinds["single"]["box_ap50"] == pytest.approx(1.0) and kinds["single"][
        "mask_ap50"
    ] == pytest.approx(1.0)
    assert kinds["occluded"]["box_ap50"] == 0.0 and kinds["cluttered"]["mask_ap50"] == 0.0
    assert kinds["all"]["box_ap50"] == pytest.approx(0.5, abs=0.01)  # half the objects found, at top scores
    expected = [image for image, _ in _items(tiny, [a, b])]  # the detector saw its validation's own inputs
    assert len(replay.seen) == 6 and all(
        torch.equal(s, e) for s, e in zip(replay.seen, expected, strict=True)
    )


def test_a_kind_without_objects_has_no_ap(tiny, tmp_path, monkeypatch):
    path = _write(tmp_path / "k.h5", ("single", "occluded"), empty={1})
    _replaying(monkeypatch, tiny, [path], ("single", "occluded"), {"single"})
    kinds = detector_ap(tiny.bundle, [path])["kinds"]
    assert kinds["occluded"]["objects"] == 0 and kinds["occluded"]["box_ap50"] is None
    assert kinds["single"]["box_ap50"] == pytest.approx(1.0) and kinds["all"]["mask_ap50"] == pytest.approx(
        1.0
    )


def test_cli_writes_json_the_report_reads(tiny, tmp_path, capsys):
    out = tmp_path / "detector-ap.json"
    assert grasp_eval(["detector-ap", "--model", str(tiny.bundle), "--data", str(tiny.data), "--split",
                       f"{SPLIT}/test", "-o", str(out)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "| all |" in printed and "mask AP@0.5" in printed
    result = json.loads(out.read_text())
    assert result["split"] == f"{SPLIT}/test" and result["format"] == "graspkit-detector-ap"
    assert result["proposals"] == 0
    assert list(result["kinds"]) == ["all", "other"] and result["kinds"]["all"]["images"] == 2
    whole, split = (result["kinds"]["all"]["matched"][p] for p in ("whole", "split"))
    assert whole[1] + split[1] == result["kinds"]["all"]["objects"]
    assert isinstance(load_run(out), DetectorAPRun)
    report = write_report([out], tmp_path / "report").read_text()
    assert "## Detector AP by scene kind" in report and f"tiny.h5, {SPLIT}/test" in report


def test_objects_are_matched_by_confident_overlapping_masks_whole_and_split_apart():
    objects = torch.zeros(3, 20, 30, dtype=torch.bool)
    objects[0, 2:8, 2:10] = True  # whole, found
    objects[1, 10:14, 2:8] = objects[1, 10:14, 20:26] = True  # split in two by something across it, found
    objects[2, 15:19, 12:18] = True  # whole, only by a detection under the score needed
    masks = objects.clone()
    masks[0, 2:8, 10:18] = True  # IoU 48 / 96: exactly MATCH, a match
    pred = {"masks": masks, "scores": torch.tensor([0.9, 0.5, 0.49])}
    assert matched(pred, {"masks": objects}) == [("whole", True), ("split", True), ("whole", False)]
    masks[1, 10:16, 2:26] = True  # the one detection spills over what lies between and below: IoU 48 / 144
    assert matched(pred, {"masks": objects})[1] == ("split", False)
    none = {"masks": torch.zeros(0, 20, 30, dtype=torch.bool), "scores": torch.zeros(0)}
    assert matched(none, {"masks": objects}) == [("whole", False), ("split", False), ("whole", False)]


def test_one_detection_over_a_target_and_the_object_across_it_matches_one_of_them():
    objects = torch.zeros(2, 20, 30, dtype=torch.bool)
    objects[0, 8:12, 0:30] = True  # the target, 120 px, cut in two by
    objects[1, 2:18, 13:17] = True  # the object across it, 64 px (on top: the target loses 16 px)
    objects[0, 8:12, 13:17] = False
    both = {"masks": (objects[0] | objects[1])[None], "scores": torch.tensor([0.9])}
    hits = matched(both, {"masks": objects})  # IoU 104 / 168 and 64 / 168: the target's only
    assert hits == [("split", True), ("whole", False)]
    objects[0, 8:12, 0:5] = objects[0, 8:12, 25:30] = False  # now 64 px each: IoU 64 / 128 with both
    both["masks"] = (objects[0] | objects[1])[None]
    assert matched(both, {"masks": objects}) == hits  # one of the two, not both


def test_pieces_below_the_smallest_object_do_not_split_it():
    objects = torch.zeros(1, 20, 30, dtype=torch.bool)
    objects[0, 2:10, 2:12] = True
    objects[0, 15, 25] = True  # a stray pixel (8-connected pieces: a diagonal neighbour would join)
    pred = {"masks": objects.clone(), "scores": torch.tensor([0.9])}
    assert matched(pred, {"masks": objects}) == [("split", True)]
    assert matched(pred, {"masks": objects}, min_piece=20) == [("whole", True)]


def test_the_table_and_headline_count_matched_objects_and_read_results_from_before_them():
    kind = {"images": 2, "objects": 3, "box_ap50": 0.5, "box_ap": 0.2, "mask_ap50": 0.4, "mask_ap": 0.1}
    counted = {**kind, "matched": {"whole": [1, 2], "split": [0, 1]}}
    new = {"kinds": {"all": counted, "occluded": counted}}
    assert table(new)[2].endswith("| 1/2 | 0/1 |")
    assert table({"kinds": {"all": kind}})[2].endswith("| - | - |")
    run = SimpleNamespace(name="d", result=new)
    assert headline([run])[0].endswith("occluded scenes 0.500 / 0.400, split targets matched 0/1")
    run.result = {"kinds": {"all": kind, "occluded": kind}}
    assert headline([run])[0].endswith("occluded scenes 0.500 / 0.400")


def test_a_broken_result_file_is_one_line(tmp_path):
    path = tmp_path / "ap.json"
    path.write_text(json.dumps({"format": "graspkit-detector-ap", "kinds": {"all": {"images": 3}}}))
    with pytest.raises(GraspDataError, match="not a detector-ap result"):
        load_run(path)


def test_the_proposals_flag_builds_the_detector_with_that_many(tiny, tmp_path, monkeypatch, capsys):
    out = tmp_path / "ap.json"
    argv = ["detector-ap", "--model", str(tiny.bundle), "--data", str(tiny.data), "-o", str(out)]
    config = Bundle(tiny.bundle).config("detector")
    own = [config.rpn_pre_nms_top_n_test, config.rpn_post_nms_top_n_test]
    for flag, built, kept in (("3", proposal_keys(3), [3, 3]), ("0", {}, own)):  # 0: the bundle's own
        replay = _replaying(monkeypatch, tiny, [tiny.data], ["other"] * 8, set())
        assert grasp_eval([*argv, "--proposals", flag]) == 0
        result = json.loads(out.read_text())
        assert replay.inference == built and result["proposals"] == int(flag) and result["first_look"] == kept
    with pytest.raises(SystemExit) as refused:
        grasp_eval([*argv, "--proposals", "-2"])
    assert refused.value.code == 2 and "--proposals" in capsys.readouterr().err


@pytest.mark.parametrize("case", ["split", "masks"])
def test_user_errors_are_one_line(tiny, tmp_path, capsys, case):
    data, extra = tiny.data, ["--split", "nope/x"]
    if case == "masks":
        data, extra = make_file(tmp_path / "nomask.h5", n=2), []
    assert grasp_eval(["detector-ap", "--model", str(tiny.bundle), "--data", str(data), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and data.name in err
    assert ("nope/x" if case == "split" else "instance masks") in err
