"""Tiny unified files with splits for training tests (instance masks, positive grasps on the object)."""

from __future__ import annotations

from pathlib import Path

import pytest

from graspdata.splits import SplitSpec, add_splits
from tests.factories import make_file

SPLIT = "image-50-25-25-seed0"


@pytest.fixture(autouse=True)
def _one_thread(one_thread):
    """Training tests run on one intra-op thread: the same arithmetic on every machine."""


@pytest.fixture(scope="session")
def tiny_file(tmp_path_factory) -> Path:
    """12 samples of 96x128 with a split of train/val/test parts."""
    path = make_file(tmp_path_factory.mktemp("data") / "tiny.h5", n=12, instance_mask_method="test")
    add_splits(path, [SplitSpec(kind="image", fractions=(0.5, 0.25, 0.25), seed=0)])
    return path


def bar_sample(i: int, size: tuple[int, int] = (64, 64)):
    """A dark bar at a random angle through the middle; its one positive grasp closes across it."""
    import cv2
    import numpy as np

    from graspdata.sample import Grasps, Sample

    rng = np.random.default_rng(100 + i)
    h, w = size
    phi = rng.uniform(0, np.pi)
    centre = np.array([w / 2 - 0.5, h / 2 - 0.5])
    along = np.array([np.cos(phi), -np.sin(phi)]) * 22
    rgb = np.full((h, w, 3), 200, np.uint8)
    a, b = (centre - along).round().astype(int), (centre + along).round().astype(int)
    cv2.line(rgb, tuple(a.tolist()), tuple(b.tolist()), (30, 60, 90), 7)
    mask = (rgb[..., 0] == 30).astype(np.uint16)
    depth = np.where(mask > 0, 0.66, 0.7).astype(np.float32)
    theta = (phi + np.pi / 2) % np.pi
    grasps = Grasps.from_params(
        np.array([[*centre, theta, 14.0, 8.0]]), np.array([True]), np.ones(1, np.int32)
    )
    return Sample(f"bar/{i:03d}", rgb, depth, grasps, object_id=f"bar{i}", source="toy", instance_mask=mask)


@pytest.fixture(scope="session")
def bars_file(tmp_path_factory) -> Path:
    """40 bar images (learnable: the grasp angle is the bar's angle plus 90 deg), split 30/5/5."""
    from graspdata.format import GraspWriter

    path = tmp_path_factory.mktemp("bars") / "bars.h5"
    sources = [{"kind": "test", "root": "mem"}]
    with GraspWriter(
        path, (64, 64), depth_kind="camera_z", sources=sources, instance_mask_method="test"
    ) as w:
        for i in range(40):
            w.append(bar_sample(i).complete())
    add_splits(path, [SplitSpec(kind="image", fractions=(0.75, 0.125, 0.125), seed=0)])
    return path
