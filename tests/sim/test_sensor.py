"""The structured-light (Kinect v1) depth model on synthetic depth images."""

import numpy as np
import pytest

from graspdata.sim.camera import intrinsics
from graspdata.sim.sensor import StructuredLight, dot_cells, projector_shadow

K = intrinsics(320, 240, 60.0)
FB = K[0, 0] * StructuredLight().baseline  # focal x baseline, px m
TABLE, BOX = 1.0, 0.7
ROWS, LEFT, RIGHT = slice(90, 150), 130, 190  # the box's rows and first/last+1 columns


def box_on_table() -> np.ndarray:
    depth = np.full((240, 320), TABLE, np.float32)
    depth[ROWS, LEFT:RIGHT] = BOX
    return depth


def shadow_width() -> int:
    return int(FB / BOX - FB / TABLE)  # disparity step, px


def test_the_projector_shadow_is_a_strip_as_wide_as_the_disparity_step_left_of_a_raised_box():
    shadow = projector_shadow(FB / box_on_table().astype(np.float64))
    width = shadow_width()
    assert width >= 8
    assert shadow[ROWS, LEFT - width : LEFT].all()  # the side away from the projector (at +x)
    assert not shadow[ROWS, : LEFT - width - 1].any()
    assert not shadow[ROWS, LEFT:].any()  # the box and the side toward the projector are lit
    assert not shadow[:90].any() and not shadow[150:].any()


def test_sensor_depth_has_shadow_holes_beside_the_box_on_the_far_side_from_the_projector():
    out, _ = StructuredLight().apply(box_on_table(), np.random.default_rng(0), K)
    width = shadow_width()
    left = np.isnan(out[ROWS, LEFT - width : LEFT]).mean()
    right = np.isnan(out[ROWS, RIGHT : RIGHT + width]).mean()
    assert left == 1.0
    assert right < 0.6 and left - right > 0.4
    flat = np.isnan(out[:60]).mean()  # far from any edge, holes are rare speckle
    assert flat < 0.05


def test_sensor_depth_lies_on_the_disparity_grid_with_holes_and_no_negative_values():
    model = StructuredLight()
    depth = box_on_table() + np.linspace(0, 0.3, 320, dtype=np.float32)[None, :]  # a slanted table
    out, drawn = model.apply(depth, np.random.default_rng(1), K)
    valid = np.isfinite(out)
    assert 0.0 < 1 - valid.mean() < 0.3
    steps = FB / out[valid].astype(np.float64) * model.subpixel
    assert np.abs(steps - np.round(steps)).max() < 1e-3
    assert (out[valid] >= model.min_range).all() and (out[valid] <= model.max_range).all()
    table = valid[:60]  # away from the box's edges (where dots of one side fill pixels of the other)
    assert np.abs(out[:60][table] - depth[:60][table]).max() < 0.03
    assert set(drawn) == {"disparity_noise", "dot_dropout"}


def test_depth_noise_grows_with_distance():
    model = StructuredLight(disparity_noise=(0.1, 0.1))
    errors = []
    for z in (0.6, 1.8):
        plane = np.full((120, 160), z, np.float32)
        out, _ = model.apply(plane, np.random.default_rng(2), K)
        errors.append(np.nanstd(out - z))
    assert errors[1] > 4 * errors[0] > 0


def test_out_of_range_depth_is_missing():
    near = np.full((60, 80), 0.3, np.float32)  # closer than a Kinect v1 measures
    near[:, 40:] = np.nan  # and nothing at all
    out, _ = StructuredLight().apply(near, np.random.default_rng(3), K)
    assert np.isnan(out).all()


def test_the_same_generator_gives_the_same_depth_and_another_one_differs():
    model, depth = StructuredLight(), box_on_table()
    a, da = model.apply(depth, np.random.default_rng(4), K)
    b, db = model.apply(depth, np.random.default_rng(4), K)
    c, _ = model.apply(depth, np.random.default_rng(5), K)
    assert np.array_equal(a, b, equal_nan=True) and da == db
    assert not np.array_equal(a, c, equal_nan=True)


@pytest.mark.parametrize("shape", [(240, 320), (100, 101)])
def test_the_dot_pattern_has_one_dot_in_every_3x3_cell_inside_the_image(shape):
    rows, cols = dot_cells(*shape)
    inside = rows >= 0
    cell_rows, cell_cols = np.nonzero(inside)
    assert (rows[inside] // 3 == cell_rows).all() and (cols[inside] // 3 == cell_cols).all()
    assert (rows[inside] < shape[0]).all() and (cols[inside] < shape[1]).all()
    h, w = (s // 3 for s in shape)
    assert inside[:h, :w].all()  # every full cell has its dot
    assert dot_cells(*shape)[0] is rows  # one fixed pattern
