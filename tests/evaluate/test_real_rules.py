"""Rules that matter on real images without K: the grasp centres on the part its point lies on, a detection
must stand on the support, and the detector sees an image in its aspect ratio."""

from __future__ import annotations

import numpy as np
import torch

from evaluate.cascade import Cascade, CascadeOptions
from evaluate.grasps import local_span
from graspdata.support import fit_support
from tests.core.test_support import tilted_scene
from train.bundle import Bundle
from train.data.detector import fit_size
from train.data.height import height_image


def ladder() -> np.ndarray:
    """Two rails 100 px apart joined by 6 px rungs: a ladder lying on the table."""
    mask = np.zeros((160, 200), bool)
    mask[20:140, 40:50] = mask[20:140, 150:160] = True
    for v in (40, 70, 100):
        mask[v : v + 6, 40:160] = True
    return mask


def test_the_centre_moves_along_the_part_under_the_point_not_the_whole_object():
    mask = ladder()
    u, v, chord = local_span(mask, 100.0, 42.0, np.pi / 2, band=4.0)  # across a rung (closing up and down)
    assert (u, round(v, 1), chord) == (100.0, 42.5, 6.0)
    u, v, chord = local_span(mask, 44.0, 60.0, 0.0, band=4.0)  # across a rail
    assert (round(u, 1), chord) == (44.5, 10.0)


def test_a_detection_stands_on_the_support_or_it_is_no_object(tiny):
    depth, _, _, box = tilted_scene()
    depth = depth.copy()
    depth[:, :120] -= 0.5  # a wall over the image's left part, half a metre above the table
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions())
    cascade.support = fit_support(depth, None)
    cascade.height = height_image(cascade.support, depth)
    wall = np.zeros_like(box)
    wall[40:80, :80] = True  # a "detection" on the wall: the support shows nowhere around it
    assert cascade.stands_on_support(box) and not cascade.stands_on_support(wall)


def test_the_detector_sees_a_square_image_square_and_a_resized_one_the_same(tiny):
    assert fit_size((480, 480), (240, 320)) == (240, 240)
    assert fit_size((1024, 1024), (240, 320)) == (240, 240)
    assert fit_size((480, 640), (240, 320)) == (240, 320)
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions())
    seen = []
    hook = cascade.detector.register_forward_pre_hook(lambda m, args: seen.append(tuple(args[0][0].shape)))
    with torch.no_grad():
        for side in (192, 384):
            rgb = np.full((side, side, 3), 180, np.uint8)
            cascade(rgb, np.full((side, side), 0.7, np.float32))
    hook.remove()
    box = cascade.det_conv["image_size"]
    side = min(box)
    assert seen == [(4, side, side), (4, side, side)]  # square, never squashed to the 4:3 box
