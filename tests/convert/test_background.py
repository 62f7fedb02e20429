import numpy as np

from graspdata.convert.background import object_mask
from tests.fake_cornell import board, object_box, scene


def shifted(image: np.ndarray, dx: int, dy: int) -> np.ndarray:
    return np.roll(image, (dy, dx), axis=(0, 1))


def truth(number: int) -> np.ndarray:
    mask = np.zeros((480, 640), bool)
    x0, y0, x1, y1 = object_box(number)
    mask[y0:y1, x0:x1] = True
    return mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


def test_finds_the_object_against_a_slightly_moved_plate():
    plate = shifted(board(seed=99), 3, -2)
    mask = object_mask(scene(100), plate)
    assert mask is not None and iou(mask, truth(100)) > 0.9


def test_keeps_the_largest_inner_component_and_fills_its_holes():
    image = scene(100)
    x0, y0, _, _ = object_box(100)
    image[y0 + 20 : y0 + 30, x0 + 20 : x0 + 30] = (225, 222, 215)  # a light spot inside the object
    image[100:110, 100:110] = (0, 0, 0)  # a small second object
    image[:, :15] = (255, 255, 255)  # something along the border
    mask = object_mask(image, board(seed=5))
    assert iou(mask, truth(100)) > 0.9


def test_empty_scene_has_no_object():
    assert object_mask(board(seed=1), board(seed=2)) is None
