"""Sign and label correctness against the image content: a bar's angle by image moments, every rotation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.format import GraspFile
from graspdata.geometry import angle_diff


def moment_angle(rgb: np.ndarray) -> float:
    """Orientation of the bright content, in degrees counter-clockwise on screen, in [0, 180)."""
    m = cv2.moments(rgb[..., 0].astype(np.float32))
    phi = 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])  # toward +v (clockwise on screen)
    return float(np.degrees(-phi) % 180)


def check_every_rotation(path, expected_count: int) -> None:
    with GraspFile(path) as f:
        assert len(f) == expected_count
        for i in range(len(f)):
            s = f.sample(i)
            (k,) = s.grasps.angle_bin  # exactly the bar's grasp
            seen = moment_angle(s.rgb)
            assert np.degrees(angle_diff(np.deg2rad(seen), np.deg2rad(k))) <= 1.0, (s.id, seen, k)
            cx, cy = np.rint(s.grasps.params[0, :2]).astype(int)
            assert s.angle[cy, cx] == k and s.quality[cy, cx] == 1


@pytest.mark.parametrize("theta", [20.0, 128.0])
def test_scene_rotations_turn_the_bar_to_its_label(bar_file, tmp_path, theta):
    out = tmp_path / "scene.h5"
    expand(bar_file(theta), out, ExpandOptions("scene-5deg", progress=False))
    check_every_rotation(out, 72)


@pytest.mark.parametrize("theta", [20.0, 128.0])
def test_ynet_rotations_turn_the_bar_to_its_label(bar_file, tmp_path, theta):
    out = tmp_path / "ynet.h5"
    expand(bar_file(theta), out, ExpandOptions("ynet-1deg", progress=False))
    check_every_rotation(out, 180)
    with GraspFile(out) as f:
        bins = f.h5["grasps/angle_bin"][:]
        rotation = f.h5["samples/rotation"][:]
    assert np.array_equal(bins, (np.rint(theta + rotation) % 180).astype(np.uint8))
    assert sorted(set(bins.tolist())) == list(range(180))  # all 180 classes
