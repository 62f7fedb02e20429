"""scene-5deg: every image rotated about its centre every 5 deg over 360 deg (detector and Q-Net data).

With `center_crop` the image is first cut to an S x S window centred on the sample's objects (instance-mask
bounding box, else the grasps' bounding box), so that the target stays in the frame at every rotation.
"""

from __future__ import annotations

import numpy as np

from graspdata.expand.base import Base, Output, rotations, tag
from graspdata.expand.options import ExpandOptions
from graspdata.expand.transform import centre_of, pad_crop, rotation, scaling, shrink
from graspdata.format import GraspFile
from graspdata.render import WARPED_FIELDS
from graspdata.sample import Sample

NAME = "scene-5deg"
STEP = 5.0
SPAN = 360.0
OPTIONS = ("center_crop", "size")


def output_size(source_size: tuple[int, int], options: ExpandOptions) -> tuple[int, int]:
    if options.size is not None:
        return int(options.size[0]), int(options.size[1])
    if options.center_crop is not None:
        return options.center_crop, options.center_crop
    return source_size


def count(f: GraspFile, n: int, options: ExpandOptions) -> int:
    """How many samples the expansion of the first n source samples writes."""
    return n * len(rotations(options.step or STEP, SPAN))


def base_of(
    sample: Sample, index: int, options: ExpandOptions, size: tuple[int, int]
) -> tuple[Base, list[str]]:
    """The (cropped, resized) image every rotation of this sample is made from."""
    window = sample.size
    origin = (0, 0)
    if options.center_crop is not None:
        window = (options.center_crop, options.center_crop)
        origin = crop_origin(sample, window)
    images = {name: pad_crop(name, getattr(sample, name), origin, window) for name in WARPED_FIELDS}
    if window != size:
        images = {name: shrink(name, image, size) for name, image in images.items()}
    to_base = scaling(size[1] / window[1], size[0] / window[0], origin)
    centre = centre_of(size)
    outputs = [
        Output(f"{sample.id}/{tag(a)}", a, rotation(a, centre)) for a in rotations(options.step or STEP, SPAN)
    ]
    return Base(sample, index, images, to_base, sample.grasps, outputs), []


def crop_origin(sample: Sample, window: tuple[int, int]) -> tuple[int, int]:
    """Top-left pixel (u, v) of the window centred on the objects, else the grasps, else the image."""
    centre = np.asarray(centre_of(sample.size))
    mask = sample.instance_mask
    if mask is not None and mask.any():
        rows, cols = np.nonzero(mask)
        centre = np.array([cols.min() + cols.max(), rows.min() + rows.max()]) / 2.0
    elif len(sample.grasps):
        corners = sample.grasps.corners.reshape(-1, 2)
        centre = (corners.min(axis=0) + corners.max(axis=0)) / 2.0
    u0, v0 = np.rint(centre - np.asarray(centre_of(window))).astype(int)
    return int(u0), int(v0)
