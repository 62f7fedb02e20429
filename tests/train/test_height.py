"""The height channel: crops read the heights of the image around them, outside it the edge's, and the
finishing depth without K is flat where the support is."""

from __future__ import annotations

import numpy as np

from graspdata.render import warp
from graspdata.support import fit_support
from tests.core.test_support import tilted_scene
from train.data.height import crop_height, flattened, height_image
from train.data.reader import crop_matrix


def test_a_crop_reads_the_heights_of_the_image_at_its_own_place():
    depth = tilted_scene()[0]
    support = fit_support(depth, None)
    image = height_image(support, depth)
    for matrix in (crop_matrix(110.0, 90.0, 80.0, 64, angle_deg=30.0), crop_matrix(200.0, 150.0, 40.0, 64)):
        crop = warp("depth_filled", depth, matrix, (64, 64))
        heights = crop_height(support, crop, matrix)
        expected = warp("depth_filled", image, matrix, (64, 64))  # the image's heights moved into the crop
        assert np.percentile(np.abs(heights - expected), 90) < 1e-3


def test_outside_the_image_a_crop_reads_the_edges_height_not_a_ramp():
    depth = tilted_scene(tilt_deg=20.0)[0]
    support = fit_support(depth, None)
    matrix = crop_matrix(160.0, 235.0, 120.0, 64)  # half the crop below the image's last row
    heights = crop_height(support, warp("depth_filled", depth, matrix, (64, 64)), matrix)
    assert np.abs(heights[-10:]).max() < 2e-3  # the table, repeated: flat, not a false slope


def test_flattened_depth_is_flat_on_the_support_and_nearer_on_objects():
    depth, _, _, box = tilted_scene(tilt_deg=20.0)
    flat = flattened(fit_support(depth, None), depth)
    assert np.ptp(flat[~box]) < 1e-3 < np.ptp(depth[~box])  # the raw depth ramps across the table
    assert np.all(flat[box] < flat[~box].min() - 0.03)
