"""grasp-eval detect: a bundle on a user's own RGB-D files, with JSON and an overlay out and one-line refusals."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import tifffile

from evaluate.cli import main
from evaluate.detect import read_depth
from graspdata.format import GraspFile


@pytest.fixture
def frame(tiny, tmp_path):
    """Sample 0 of the tiny file as a user's files: RGB PNG, depth in metres (.npy, .tiff) and in mm (PNG)."""
    with GraspFile(tiny.data) as f:
        a = f.read(0, ("rgb", "depth_filled", "instance_mask"))
    rgb, depth = tmp_path / "rgb.png", a["depth_filled"]
    cv2.imwrite(str(rgb), cv2.cvtColor(a["rgb"], cv2.COLOR_RGB2BGR))
    np.save(tmp_path / "depth.npy", depth)
    tifffile.imwrite(tmp_path / "depth.tiff", depth)
    cv2.imwrite(str(tmp_path / "depth.png"), np.round(depth * 1000).astype(np.uint16))
    return tmp_path, a["instance_mask"] > 0


def _detect(model, folder, depth: str, out: str, *extra: str) -> int:
    return main(["detect", "--model", str(model), "--rgb", str(folder / "rgb.png"), "--depth",
                 str(folder / depth), "-o", str(folder / out), *extra])  # fmt: skip


def test_ranked_grasps_and_an_overlay_on_the_object(tiny, frame, blob_detector, capsys):
    folder, mask = frame
    assert _detect(tiny.bundle, folder, "depth.npy", "out") == 0
    record = json.loads((folder / "out/grasps.json").read_text())
    grasps = record["grasps"]
    assert grasps and [g["rank"] for g in grasps] == list(range(1, len(grasps) + 1))
    best = grasps[0]
    assert mask[round(best["v"]), round(best["u"])]
    assert best["opening_px"] > 0 and best["opening_m"] is None and record["K"] is None
    overlay = cv2.imread(str(folder / "out/overlay.png"))
    assert overlay is not None and overlay.shape[1] > overlay.shape[0]
    assert "best grasp at" in capsys.readouterr().out


def test_depth_in_millimetres_and_tiff_give_the_same_grasps(tiny, frame, blob_detector):
    """The metre files give the same grasps; the millimetre PNG the same metres to within its rounding (an
    untrained Q-Net's peak can move with a 0.5 mm step, so its grasp is checked to lie on the object only)."""
    folder, mask = frame
    for depth, out in (("depth.npy", "a"), ("depth.tiff", "b"), ("depth.png", "c")):
        assert _detect(tiny.bundle, folder, depth, out) == 0
    found = [json.loads((folder / o / "grasps.json").read_text())["grasps"][0] for o in "abc"]
    assert found[0] == found[1]
    metres, millimetres = read_depth(folder / "depth.npy"), read_depth(folder / "depth.png")
    assert np.array_equal(np.isnan(metres), np.isnan(millimetres))
    assert np.nanmax(np.abs(millimetres - metres)) <= 0.0005 + 1e-6
    assert mask[round(found[2]["v"]), round(found[2]["u"])]


def test_intrinsics_give_metric_openings_and_a_peer_runs_too(tiny, frame, blob_detector):
    folder, _ = frame
    assert _detect(tiny.bundle, folder, "depth.npy", "k", "--K", "150,150,63.5,47.5") == 0
    best = json.loads((folder / "k/grasps.json").read_text())["grasps"][0]
    assert best["opening_m"] > 0
    assert _detect(tiny.peer, folder, "depth.npy", "peer") == 0
    assert (folder / "peer/overlay.png").is_file()


@pytest.mark.parametrize(
    "depth, extra, message",
    [
        ("missing.tiff", [], "no such depth image"),
        ("small.npy", [], "depth is 20x30, the RGB 96x128"),
        ("mm.npy", [], "not metres"),
        ("eight.png", [], "8-bit depth holds no metric depth"),
        ("depth.npy", ["--K", "1,2,3"], "expected fx,fy,cx,cy"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tiny, frame, capsys, depth, extra, message):
    folder, _ = frame
    np.save(folder / "small.npy", np.full((20, 30), 0.7, np.float32))
    np.save(folder / "mm.npy", np.full((96, 128), 700.0, np.float32))
    cv2.imwrite(str(folder / "eight.png"), np.full((96, 128), 180, np.uint8))
    assert _detect(tiny.bundle, folder, depth, "bad", *extra) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (folder / "bad").exists()
