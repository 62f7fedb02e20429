"""GraspFile.read_warped: crops and rotations cut on the fly equal what `graspdata expand` writes, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import graspdata.imagecache
from graspdata.errors import GraspDataError
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.expand.transform import centre_of, rotation
from graspdata.expand.ynet import crop_matrix
from graspdata.format import GraspFile
from graspdata.render import RENDERED_FIELDS


def _same(got: dict[str, np.ndarray], sample, where: str) -> None:
    for name in RENDERED_FIELDS:
        want = getattr(sample, name)
        assert got[name].dtype == want.dtype and got[name].tobytes() == want.tobytes(), (where, name)


def test_ynet_crops_on_the_fly_equal_the_expanded_file(mixed_file, tmp_path):
    out = tmp_path / "ynet.h5"
    expand(
        mixed_file, out, ExpandOptions("ynet-1deg", step=23.0, crop_size=48, crop_margin=1.2, progress=False)
    )
    with GraspFile(out) as expanded, GraspFile(mixed_file) as src:
        for k in range(len(expanded)):
            sample = expanded.sample(k)
            i, j = int(sample.extra["source_index"]), int(sample.extra["source_grasp"])
            matrix = crop_matrix(src.grasps(i).params[j], float(sample.extra["rotation"]), 48, 1.2)
            got = src.read_warped(i, RENDERED_FIELDS, matrix, (48, 48), select=[j])
            _same(got, sample, sample.id)
            moved = src.warped_grasps(i, matrix, (48, 48), select=[j])
            assert np.array_equal(moved.params, sample.grasps.params)
            assert moved.angle_bin.tolist() == sample.grasps.angle_bin.tolist()


def test_scene_rotations_on_the_fly_equal_the_expanded_file(mixed_file, tmp_path):
    out = tmp_path / "scene.h5"
    expand(mixed_file, out, ExpandOptions("scene-5deg", step=35.0, progress=False))
    with GraspFile(out) as expanded, GraspFile(mixed_file) as src:
        size = src.image_size
        for k in range(len(expanded)):
            sample = expanded.sample(k)
            i, angle = int(sample.extra["source_index"]), float(sample.extra["rotation"])
            matrix = rotation(angle, centre_of(size))
            _same(src.read_warped(i, RENDERED_FIELDS, matrix, size), sample, sample.id)
            assert np.array_equal(src.warped_grasps(i, matrix, size).params, sample.grasps.params)


def test_many_crops_of_one_image_decode_it_once(mixed_file, monkeypatch):
    decoded = []
    real = graspdata.imagecache._decode
    monkeypatch.setattr(graspdata.imagecache, "_decode", lambda *a: (decoded.append(a[3:]), real(*a)))
    with GraspFile(mixed_file) as f:
        params = f.grasps(1).params[0]
        crops = [
            f.read_warped(1, ("rgb", "depth_filled"), crop_matrix(params, a, 32), (32, 32)) for a in range(40)
        ]
    assert len(decoded) == 2  # one whole-image chunk per field
    crops[0]["rgb"][:] = 0  # the crop is the caller's: the cached image is untouched
    with GraspFile(mixed_file) as f:
        again = f.read_warped(1, ("rgb",), crop_matrix(params, 0, 32), (32, 32))
    assert again["rgb"].any()


def test_a_lazy_read_decodes_only_the_tiles_of_its_window(mixed_file, tmp_path, monkeypatch):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("ynet-1deg", step=45.0, crop_size=24, lazy=True, progress=False))
    decoded = []
    real = graspdata.imagecache._decode
    monkeypatch.setattr(graspdata.imagecache, "_decode", lambda *a: (decoded.append(a[3:]), real(*a)))
    with GraspFile(lazy) as f:
        f.read(0, ("rgb",))
        h, w = f.h5["lazy/rgb"].shape[1:3]
        tiles = -(-h // 64) * -(-w // 64)
        assert 0 < len(decoded) < tiles
        first = len(decoded)
        f.read(1, ("rgb",))  # the next rotation of the same crop: the same tiles, decoded already
        assert len(decoded) == first


def test_read_warped_refuses_what_it_cannot_do(mixed_file, tmp_path):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("scene-5deg", step=90.0, lazy=True, progress=False))
    with GraspFile(lazy) as f, pytest.raises(GraspDataError, match="lazy file"):
        f.read_warped(0, ("rgb",), np.eye(2, 3), (8, 8))
    with GraspFile(mixed_file) as f:
        with pytest.raises(ValueError, match="cannot warp"):
            f.read_warped(0, ("camera_K",), np.eye(2, 3), (8, 8))
        with pytest.raises(GraspDataError, match=r"sample index 3 out of range \(0\.\.2\)"):
            f.read_warped(3, ("rgb",), np.eye(2, 3), (8, 8))
