"""The image plane's frame, outlines, overlays and picking (no browser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from annotate import scene
from annotate.model import Grasp
from graspdata.geometry import params_to_corners

FRAME = scene.ImageFrame((240, 320))


def test_pixels_and_world_round_trip_and_centre():
    assert FRAME.pixel(*FRAME.world(12.5, 200.0)[:2]) == pytest.approx((12.5, 200.0))
    assert FRAME.world(159.5, 119.5)[:2] == pytest.approx((0, 0))  # the image centre is the origin
    assert FRAME.extent == (1.0, 0.75)


def test_a_ray_from_above_hits_the_pixel_below():
    eye = (0.0, 0.0, -3.0)
    point = FRAME.world(40.0, 30.0)
    assert FRAME.hit(eye, point - np.array(eye)) == pytest.approx((40.0, 30.0))
    assert FRAME.towards(eye, 0.5 * (point + np.array(eye))) == pytest.approx((40.0, 30.0))
    assert FRAME.hit(eye, (1.0, 0.0, 0.0)) is None


@pytest.mark.parametrize("theta", [0.0, 0.4, 1.5, 2.9])
def test_pose_round_trip_and_the_frame_x_axis_is_the_closing_axis(theta):
    g = Grasp.make(100, 60, theta, 30, 10)
    position, (w, x, y, z) = FRAME.pose(g)
    cx, cy, back = FRAME.unpose(position, (w, x, y, z))
    assert (cx, cy) == pytest.approx((100, 60))
    assert math.remainder(back - g.theta, math.pi) == pytest.approx(0, abs=1e-9)
    x_axis = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z)])
    assert x_axis == pytest.approx([math.cos(theta), -math.sin(theta)])  # in (u, v): v down


def test_outline_layers_fingers_are_the_jaw_edges():
    g = Grasp.make(50, 40, 0.3, 30, 10, positive=False)
    layers = scene.outline([g])
    c = params_to_corners(np.array([g.params]))[0]
    assert layers["fingers"][0][:, :, :2] == pytest.approx(np.array([c[[1, 2]], c[[3, 0]]]))
    assert layers["axis"][0].shape == (1, 2, 3)
    assert np.linalg.norm(np.diff(layers["axis"][0][0, :, :2], axis=0)) == pytest.approx(30)
    assert (layers["edges"][1] == scene.NEGATIVE).all()


def test_pick_prefers_the_smallest_rectangle_under_the_pointer():
    big, small = Grasp.make(50, 50, 0, 60, 40), Grasp.make(55, 50, 0, 10, 6)
    assert scene.pick([big, small], 55, 50) == 1
    assert scene.pick([big, small], 30, 50) == 0
    assert scene.pick([big, small], 200, 200) is None


def test_picture_shows_depth_and_quality_when_asked():
    rgb = np.full((4, 5, 3), 100, np.uint8)
    depth = np.linspace(0.5, 1.0, 20, dtype=np.float32).reshape(4, 5)
    quality = np.zeros((4, 5), np.uint8)
    quality[1, 2] = 1
    assert np.array_equal(scene.picture(rgb, None, None), rgb)
    assert not np.array_equal(scene.picture(rgb, depth, None), rgb)
    blended = scene.picture(rgb, None, quality)
    changed = np.argwhere((blended != rgb).any(-1))
    assert changed.tolist() == [[1, 2]]
