"""The baselines' windowed mask reads give what the whole image gives."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from evaluate.baselines import TIE, heuristic_candidates, most_interior, random_grasp


def _whole_image_interior(mask: np.ndarray) -> tuple[int, int]:
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 3)
    v, u = np.unravel_index(int(np.argmax(dist >= dist.max() - TIE)), dist.shape)
    return int(u), int(v)


def _masks() -> list[np.ndarray]:
    """A filled box (the ring of background matters most there), boxes on every image edge, blobs."""
    out = []
    for rows, cols in (
        (np.s_[20:40], np.s_[30:70]),
        (np.s_[0:25], np.s_[50:90]),
        (np.s_[60:80], np.s_[0:30]),
        (np.s_[70:80], np.s_[100:120]),
        (np.s_[0:80], np.s_[0:120]),
    ):
        m = np.zeros((80, 120), bool)
        m[rows, cols] = True
        out.append(m)
    holed = np.zeros((60, 80), bool)  # a tie along the ridge that float sums once broke by position
    holed[16:34, 19:50] = True
    holed[24, 34] = False
    out.append(holed)
    rng = np.random.default_rng(0)
    for _ in range(30):
        m = np.zeros((80, 120), np.uint8)
        for _ in range(rng.integers(1, 4)):
            centre = (int(rng.integers(0, 120)), int(rng.integers(0, 80)))
            axes = (int(rng.integers(3, 30)), int(rng.integers(3, 20)))
            cv2.ellipse(m, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        out.append(m.astype(bool))
    return out


@pytest.mark.parametrize("k", range(36))
def test_the_most_interior_pixel_is_the_whole_images(k):
    mask = _masks()[k]
    assert most_interior(mask) == _whole_image_interior(mask)


def test_the_heuristic_candidates_include_the_most_interior_pixel_of_a_box():
    mask = np.zeros((80, 120), bool)
    mask[20:41, 40:61] = True  # a square: its centre (50, 30) alone lies farthest in
    assert most_interior(mask) == (50, 30)
    assert (50.0, 30.0) in {(u, v) for u, v, _ in heuristic_candidates(mask)}


def test_a_random_grasp_draws_the_same_pixel_as_from_the_whole_image():
    mask = _masks()[8]
    rows, cols = np.nonzero(mask)
    k = int(np.random.default_rng(3).integers(len(rows)))
    u, v, _ = random_grasp(mask, np.random.default_rng(3))
    assert (u, v) == (float(cols[k]), float(rows[k]))


def test_an_empty_mask_has_no_interior():
    with pytest.raises(ValueError, match="empty"):
        most_interior(np.zeros((8, 8), bool))


def test_an_instance_id_mask_counts_every_nonzero_pixel():
    ids = np.zeros((40, 40), np.uint16)
    ids[10:31, 10:31] = 256  # a cast to uint8 would make it background
    assert most_interior(ids) == most_interior(ids != 0) == (20, 20)
