import cv2
import numpy as np
import pytest

from graspdata.geometry import angle_diff
from graspdata.labels import label_maps
from graspdata.masks import bounds, mask_heuristic_grasp, min_area_rect, pixels, points_rect


def bar(cx: float, cy: float, theta: float, short: float, long: float, size=(120, 160)) -> np.ndarray:
    """A filled rectangle whose short side points along theta (our convention), as a bool mask."""
    quality, _, _ = label_maps(np.array([[cx, cy, theta, short, long]]), np.array([True]), size)
    return quality.astype(bool)


@pytest.mark.parametrize("degrees", range(0, 180, 5))
def test_rotated_bar_closes_across_its_short_side(degrees):
    theta = np.deg2rad(degrees)
    rect = min_area_rect(bar(80.3, 60.6, theta, 14, 70))
    assert np.degrees(angle_diff(rect[2], theta)) < 1.5
    assert 0 <= rect[2] < np.pi
    assert abs(rect[0] - 80.3) < 0.7 and abs(rect[1] - 60.6) < 0.7
    assert abs(rect[3] - 14) < 1.5 and abs(rect[4] - 70) < 1.5


def test_screen_directions_without_our_geometry():
    horizontal = np.zeros((40, 60), bool)
    horizontal[18:22, 5:55] = True  # long along u: the fingers close along v
    assert np.isclose(min_area_rect(horizontal)[2], np.pi / 2)
    assert np.allclose(min_area_rect(horizontal)[[0, 1, 3, 4]], [29.5, 19.5, 4, 50])
    assert np.isclose(min_area_rect(horizontal.T)[2], 0.0)
    rising = np.zeros((60, 60), np.uint8)
    cv2.line(rising, (10, 50), (50, 10), 1, thickness=5)  # up and to the right on screen: long axis at 45 deg
    assert np.degrees(angle_diff(min_area_rect(rising)[2], np.deg2rad(135))) < 1.0


def test_degenerate_masks():
    assert min_area_rect(np.zeros((8, 8), bool)) is None
    assert mask_heuristic_grasp(np.zeros((8, 8), bool)) is None
    dot = np.zeros((8, 8), bool)
    dot[3, 4] = True
    assert np.allclose(min_area_rect(dot)[[0, 1, 3, 4]], [4, 3, 1, 1])
    line = np.zeros((8, 20), bool)
    line[2, 3:13] = True
    assert np.allclose(min_area_rect(line)[[2, 3, 4]], [np.pi / 2, 1, 10])


def test_points_rect_of_a_box():
    rect = points_rect(np.array([[10, 20], [50, 20], [50, 30], [10, 30]]))
    assert np.allclose(rect, [30, 25, np.pi / 2, 10, 40])


def test_heuristic_grasp_snaps_into_a_bent_object():
    u_shape = np.zeros((60, 60), bool)
    u_shape[10:50, 10:16] = u_shape[10:50, 44:50] = u_shape[44:50, 10:50] = True
    u, v, theta = mask_heuristic_grasp(u_shape)
    assert u_shape[int(v), int(u)]
    assert not u_shape[int(np.nonzero(u_shape)[0].mean()), int(np.nonzero(u_shape)[1].mean())]
    assert 0 <= theta < np.pi


def test_heuristic_grasp_of_a_bar():
    u, v, theta = mask_heuristic_grasp(bar(60, 50, np.deg2rad(30), 10, 60))
    assert abs(u - 60) <= 1 and abs(v - 50) <= 1
    assert np.degrees(angle_diff(theta, np.deg2rad(30))) < 1.5


def _blobs(seed: int, shape=(120, 160)) -> list[np.ndarray]:
    """Random masks of every placement: inside, touching each border, a corner, scattered pixels, empty."""
    rng = np.random.default_rng(seed)
    out = [np.zeros(shape, bool), rng.random(shape) < 0.01]
    for r0, c0 in ((40, 60), (0, 70), (100, 0), (50, 140), (110, 150), (0, 0)):
        m = np.zeros(shape, bool)
        m[r0 : r0 + int(rng.integers(3, 25)), c0 : c0 + int(rng.integers(3, 25))] = True
        out.append(m)
    return out


@pytest.mark.parametrize("seed", range(3))
def test_pixels_are_nonzero_in_its_order(seed):
    blobs = _blobs(seed)
    views = (
        [m.T for m in blobs] + [m[:, 1:] for m in blobs] + [m[3:, :-5] for m in blobs]
    )  # odd widths, strides
    for mask in blobs + views:
        rows, cols = pixels(mask)
        want = np.nonzero(mask)
        assert np.array_equal(rows, want[0]) and np.array_equal(cols, want[1])
        r, c = bounds(mask, 5)
        assert mask[r, c].sum() == mask.sum()  # the box holds every pixel
        assert pixels(mask.astype(np.uint16) * 7)[1].tolist() == want[1].tolist()  # any dtype: its nonzeros
