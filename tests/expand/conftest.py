"""Synthetic unified files for the expansion tests: a thin bright bar at a known angle, with its grasp."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest

from graspdata.format import GraspWriter
from graspdata.sample import Grasps, Sample

SIZE = (120, 160)
BAR = 60.0  # bar length = grasp opening (px)
K = np.array([[200.0, 0.0, 79.5], [0.0, 200.0, 59.5], [0.0, 0.0, 1.0]], np.float32)


def bar_sample(
    i: int,
    theta_deg: float,
    size: tuple[int, int] = SIZE,
    centre: tuple[float, float] | None = None,
    extra_grasps: np.ndarray | None = None,
) -> Sample:
    """A black image with a white antialiased bar through `centre` along theta (counter-clockwise on screen)."""
    h, w = size
    cx, cy = centre if centre is not None else ((w - 1) / 2, (h - 1) / 2)
    t = np.deg2rad(theta_deg)
    d = np.array([np.cos(t), -np.sin(t)]) * BAR / 2
    shift = 4
    p0 = np.rint((np.array([cx, cy]) - d) * (1 << shift)).astype(int)
    p1 = np.rint((np.array([cx, cy]) + d) * (1 << shift)).astype(int)
    rgb = np.zeros((h, w, 3), np.uint8)
    cv2.line(rgb, tuple(p0.tolist()), tuple(p1.tolist()), (255, 255, 255), 3, cv2.LINE_AA, shift)
    mask = (rgb[..., 0] > 0).astype(np.uint16)
    depth = np.where(mask > 0, 0.65, 0.7).astype(np.float32)
    depth[5:9, 5:9] = np.nan
    params = [[cx, cy, t % np.pi, BAR, 10.0]]
    if extra_grasps is not None:
        params += extra_grasps.tolist()
    positive = np.ones(len(params), bool)
    positive[1::2] = False
    grasps = Grasps.from_params(np.asarray(params), positive, instance=np.ones(len(params), np.int32))
    pose = np.eye(4, dtype=np.float32)
    pose[:3, 3] = (0.1, -0.2, 0.9)
    pose[:3, :3] = cv2.Rodrigues(np.array([0.3, -0.2, 0.1]))[0]
    return Sample(
        f"bar/{i:03d}",
        rgb,
        depth,
        grasps,
        object_id=f"obj{i % 2}",
        source=f"mem://{i}",
        instance_mask=mask,
        camera_K=K,
        camera_pose=pose,
    )


def write_file(path: Path, samples: list[Sample], splits: dict | None = None) -> Path:
    with GraspWriter(
        path, samples[0].size, depth_kind="camera_z", sources=[{"kind": "test", "root": "mem"}]
    ) as w:
        for s in samples:
            w.append(s.complete())
        w.log("a source warning")
        for name, parts in (splits or {}).items():
            w.add_split(name, parts, {"seed": 7})
    return path


@pytest.fixture(name="bar_sample")
def bar_sample_fixture() -> Callable[..., Sample]:
    """bar_sample(i, theta_deg, ...) as a fixture."""
    return bar_sample


@pytest.fixture
def bar_file(tmp_path: Path) -> Callable[..., Path]:
    """make(theta_deg=..., n=..., **bar_sample kwargs) -> a unified file of n bar samples."""

    def make(theta_deg: float = 20.0, n: int = 1, name: str = "src.h5", **kwargs) -> Path:
        samples = [bar_sample(i, theta_deg + 31 * i, **kwargs) for i in range(n)]
        return write_file(tmp_path / name, samples)

    return make


@pytest.fixture
def mixed_file(tmp_path: Path) -> Path:
    """Three samples with three grasps each (positive, negative, positive), a hole, and a split."""
    extra = np.array([[60.0, 50.0, 1.0, 30.0, 8.0], [100.0, 70.0, 2.5, 24.0, 6.0]])
    samples = [bar_sample(i, 15.0 + 40 * i, extra_grasps=extra) for i in range(3)]
    split = {"image-wise": {"train": np.array([0, 2]), "test": np.array([1])}}
    return write_file(tmp_path / "mixed.h5", samples, split)


def grow_lazy(path: Path, n: int) -> Path:
    """Repeat the samples of a lazy file (in place) until it holds n: the tables a read touches grow with it."""
    with h5py.File(path, "a") as h5:
        m = h5["samples/id"].shape[0]
        copies = -(-n // m)
        for name in ("lazy/base", "lazy/matrix"):
            _set(h5[name], np.concatenate([h5[name][:]] * copies)[:n])
        offsets = h5["grasps/offsets"][:]
        per_copy = int(offsets[-1])
        grown = np.concatenate([offsets[:-1] + k * per_copy for k in range(copies)] + [[copies * per_copy]])
        _set(h5["grasps/offsets"], grown[: n + 1])
        for name in ("params", "corners", "positive", "instance", "score", "angle_bin"):
            _set(h5[f"grasps/{name}"], np.concatenate([h5[f"grasps/{name}"][:]] * copies)[: grown[n]])
        h5["samples/id"].resize(n, axis=0)
    return path


def _set(ds: h5py.Dataset, values: np.ndarray) -> None:
    ds.resize(len(values), axis=0)
    ds[:] = values
