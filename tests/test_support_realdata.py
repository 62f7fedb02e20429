"""The support fit and the support-surface segmentation on every genuine Cornell and Jacquard sample.

Support pixels are found without the fit: Jacquard's are those off its dataset mask; Cornell's are the white
board's (bright, unsaturated pixels below the upright panel, whose foot lies above row 150 in these images),
away from the object that the background plate shows.
"""

import cv2
import numpy as np
import pytest

from graspdata.cli import main
from graspdata.format import GraspFile
from graspdata.support import fit_support

pytestmark = pytest.mark.realdata
PLATE = "cornell/backgrounds/pcdb0002r.png"


@pytest.fixture(scope="module")
def files(realdata, tmp_path_factory):
    out = tmp_path_factory.mktemp("support")
    runs = {
        "cornell": ["cornell", "--background", str(realdata / PLATE)],
        "cornell-support": ["cornell", "--masks", "support"],
        "jacquard": ["jacquard", "--size", "480", "480"],
        "jacquard-stereo": ["jacquard", "--depth", "stereo"],
    }
    for name, (kind, *extra) in runs.items():
        args = ["convert", kind, str(realdata / kind), "-o", str(out / f"{name}.h5"), "--quiet", *extra]
        assert main(args) == 0
    return {name: GraspFile(out / f"{name}.h5") for name in runs}


def _disc(n: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (n, n))


def support_pixels(name: str, rgb: np.ndarray, obj: np.ndarray, depth: np.ndarray) -> np.ndarray:
    away = ~cv2.dilate(obj.astype(np.uint8), _disc(31)).astype(bool) & np.isfinite(depth)
    if name.startswith("jacquard"):
        return away
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    board = (hsv[..., 2] > 150) & (hsv[..., 1] < 60)
    board[:150] = False
    return cv2.erode(board.astype(np.uint8), _disc(15)).astype(bool) & away


@pytest.mark.parametrize("name", ["cornell", "jacquard", "jacquard-stereo"])
def test_support_within_5_mm_and_objects_read_positive(files, name):
    f = files[name]
    for i in range(len(f)):
        a = f.read(i, ("rgb", "depth", "depth_filled", "instance_mask"))
        height = fit_support(a["depth"], None, f.attrs["depth_kind"]).height(a["depth_filled"])
        obj = a["instance_mask"] > 0
        support = support_pixels(name, a["rgb"], obj, a["depth"])
        assert np.percentile(np.abs(height[support]), 95) < 0.005, (name, i)
        inside = cv2.erode(obj.astype(np.uint8), _disc(5)).astype(bool)
        # Cornell's Kinect barely sees thin dark objects (sunglasses, a marker): their upper tenth still reads
        # above the board; Jacquard's objects stand 1-6 cm tall.
        assert np.percentile(height[inside], 90) > (0.001 if name == "cornell" else 0.01), (name, i)


def test_segmentation_agrees_with_the_background_plate(files):
    plate, segmented = files["cornell"], files["cornell-support"]
    assert segmented.h5["samples/instance_mask"].attrs["method"] == "support-segmentation"
    ious, hits = [], []
    for i in range(len(plate)):
        p = plate.read(i, ("instance_mask",))["instance_mask"] > 0
        m = segmented.read(i, ("instance_mask",))["instance_mask"] > 0
        ious.append((p & m).sum() / max(1, (p | m).sum()))
        g = segmented.grasps(i)
        hits += [bool(m[round(cy), round(cx)]) for cx, cy, *_ in g.params[g.positive]]
    assert min(ious) > 0.5 and np.mean(ious) > 0.8
    assert np.mean(hits) > 0.9
