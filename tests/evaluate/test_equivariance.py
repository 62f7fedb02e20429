"""Scale equivariance: an image resized by 0.5 and by 2 gets its grasp at the scaled place, with the same angle
and the same rectangle-metric outcome (the detector's input, the crops and the opening follow the image)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from evaluate.cascade import Cascade, CascadeOptions
from graspdata.format import GraspFile
from graspdata.geometry import rect_match
from train.bundle import Bundle

BASE = 2.0  # the tiny sample upsampled first, so that at 0.5x its objects stay above the crops' floors


def resized(arrays: dict, scale: float) -> dict:
    h, w = arrays["rgb"].shape[:2]
    size = (round(w * scale), round(h * scale))
    smooth = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return {
        "rgb": cv2.resize(arrays["rgb"], size, interpolation=smooth),
        "depth": cv2.resize(arrays["depth_filled"], size, interpolation=smooth),
        "mask": cv2.resize(arrays["instance_mask"], size, interpolation=cv2.INTER_NEAREST_EXACT),
    }


def scaled(params: np.ndarray, s: float) -> np.ndarray:
    out = np.array(params, np.float64)
    out[:, [0, 1]] = (out[:, [0, 1]] + 0.5) * s - 0.5
    out[:, [3, 4]] *= s
    return out


@pytest.fixture(scope="module")
def base(tiny):
    with GraspFile(tiny.data) as f:
        arrays = f.read(0, ("rgb", "depth_filled", "instance_mask"))
        g = f.grasps(0)
    return resized(arrays, BASE), scaled(g.params[g.positive], BASE)


@pytest.mark.parametrize("detector", ["oracle", "model"])
def test_resizing_by_half_and_double_scales_the_grasp(tiny, base, detector, monkeypatch, one_thread):
    from tests.evaluate.tinybundles import patch_blob_detector

    if detector == "model":
        patch_blob_detector(
            monkeypatch
        )  # Mask R-CNN runs on the fitted input; the blob stands for its output
    image, truth = base
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector=detector))
    ref = cascade(image["rgb"], image["depth"], instance_mask=image["mask"])[0]
    hit = rect_match(ref.params, truth)
    for s in (0.5, 2.0):
        small = resized(
            {"rgb": image["rgb"], "depth_filled": image["depth"], "instance_mask": image["mask"]}, s
        )
        g = cascade(small["rgb"], small["depth"], instance_mask=small["mask"])[0]
        centre = (np.array([ref.u, ref.v]) + 0.5) * s - 0.5
        assert np.hypot(g.u - centre[0], g.v - centre[1]) <= 2.0 * max(s, 1.0), s
        assert abs((g.theta - ref.theta + np.pi / 2) % np.pi - np.pi / 2) <= np.deg2rad(3), s
        assert g.opening == pytest.approx(ref.opening * s, rel=0.1), s
        assert rect_match(g.params, scaled(truth, s)) == hit, s
