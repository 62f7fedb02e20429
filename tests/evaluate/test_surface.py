"""The surface an object stands on, read within the object's box: the same value as over the whole image."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from evaluate.grasps import RING, complete, surface_depth


def _whole_image_surface(mask: np.ndarray, depth: np.ndarray) -> float:
    """The rule of surface_depth made over the whole image (the reference)."""
    m = mask.astype(np.uint8)
    outer = cv2.dilate(m, np.ones((2 * RING[1] + 1,) * 2, np.uint8)).astype(bool)
    inner = cv2.dilate(m, np.ones((2 * RING[0] + 1,) * 2, np.uint8)).astype(bool)
    values = depth[outer & ~inner]
    values = values[np.isfinite(values)]
    return (
        float(np.percentile(values, 90))
        if values.size
        else float(np.percentile(depth[np.isfinite(depth)], 90))
    )


def _scene(seed: int, r0: int, c0: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    depth = (0.7 + 0.05 * rng.random((120, 160))).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = np.nan  # holes
    mask = np.zeros(depth.shape, bool)
    mask[r0 : r0 + 14, c0 : c0 + 30] = True
    depth[mask] = 0.62
    return mask, depth


@pytest.mark.parametrize("corner", [(50, 60), (0, 70), (106, 0), (40, 130), (106, 130)])
def test_surface_is_the_whole_image_rule(corner):
    mask, depth = _scene(sum(corner), *corner)
    assert surface_depth(mask, depth) == _whole_image_surface(mask, depth)


def test_a_ring_wholly_in_holes_falls_back_to_the_image():
    mask, depth = _scene(1, 50, 60)
    ring = cv2.dilate(mask.astype(np.uint8), np.ones((51, 51), np.uint8)).astype(bool) & ~mask
    depth[ring] = np.nan
    assert surface_depth(mask, depth) == _whole_image_surface(mask, depth)


def test_an_empty_mask_stands_on_the_image_s_surface():
    _, depth = _scene(3, 50, 60)
    assert surface_depth(np.zeros(depth.shape, bool), depth) == float(np.nanpercentile(depth, 90))


def test_a_grasp_reads_the_object_under_it():
    mask, depth = _scene(2, 50, 60)
    g = complete(70.0, 56.0, np.pi / 2, mask, depth, 500.0)  # closing along v, across the 14 px side
    assert abs(g.u - 70.0) < 1e-9 and abs(g.v - 56.5) < 1e-9  # moved to the chord's middle
    assert g.depth > 0.62 and g.opening_m is not None
