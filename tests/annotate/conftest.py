"""Small unified files for the annotator's tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from graspdata.format import GraspWriter
from graspdata.sample import Grasps, Sample

SIZE = (96, 128)


def scene(i: int, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A table with two objects: RGB and depth (metres, a few holes)."""
    h, w = size
    rng = np.random.default_rng(i)
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[:] = np.linspace(150, 200, w, dtype=np.uint8)[None, :, None]
    depth = np.full((h, w), 0.70, np.float32)
    box = (int(w * 0.2), int(h * 0.3), int(w * 0.45), int(h * 0.7))
    cv2.rectangle(rgb, box[:2], box[2:], (200, 60, 40), -1)
    cv2.rectangle(depth, box[:2], box[2:], 0.64, -1)
    centre, radius = (int(w * 0.7), int(h * 0.5)), max(4, min(h, w) // 7)
    cv2.circle(rgb, centre, radius, (40, 90, 200), -1)
    cv2.circle(depth, centre, radius, 0.62, -1)
    depth[rng.random((h, w)) < 0.01] = np.nan
    return rgb, depth


def make_sample(i: int, size: tuple[int, int] = SIZE, n_pos: int = 2, n_neg: int = 1) -> Sample:
    h, w = size
    rng = np.random.default_rng(100 + i)
    m = n_pos + n_neg
    params = np.column_stack(
        [
            rng.uniform(0.3, 0.7, m) * w,
            rng.uniform(0.3, 0.7, m) * h,
            rng.uniform(0, np.pi, m),
            rng.uniform(0.1, 0.25, m) * w,
            rng.uniform(0.04, 0.08, m) * w,
        ]
    )
    rgb, depth = scene(i, size)
    grasps = Grasps.from_params(params, np.arange(m) < n_pos)
    return Sample(f"test/{i:03d}", rgb, depth, grasps, object_id=f"obj{i % 2}", source=f"mem://{i}")


def write_file(
    path: Path, size: tuple[int, int] = SIZE, counts=((2, 1), (3, 0), (0, 0), (1, 2), (2, 0))
) -> Path:
    """A valid unified file; sample k has counts[k] = (positive, negative) grasps."""
    with GraspWriter(path, size, depth_kind="camera_z", sources=[{"kind": "test", "root": "mem"}]) as writer:
        for i, (n_pos, n_neg) in enumerate(counts):
            writer.append(make_sample(i, size, n_pos, n_neg).complete())
        writer.log("test file: nothing dropped")
    return path


@pytest.fixture
def grasp_file(tmp_path: Path) -> Path:
    return write_file(tmp_path / "set.h5")


@pytest.fixture
def make_file():
    """The factory itself, for tests that need another size or other counts."""
    return write_file


CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture(scope="module")
def browser(chromium):
    """One headless Chromium for a test module."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        yield launched
        launched.close()


@pytest.fixture
def serve(tmp_path):
    """Start an annotator on a free port for a file; stopped (without saving) after the test."""
    from annotate.app import Annotator
    from annotate.session import Session

    started = []

    def start(path: Path, **kwargs) -> Annotator:
        app = Annotator(Session(path), port=0, autosave=None, **kwargs)
        started.append(app)
        return app

    yield start
    for app in started:
        app.close(save=False)


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """The evaluation tests' tiny data file and cascade bundle (tests/evaluate/tinybundles.py), once a session."""
    from tests.evaluate.tinybundles import make_tiny

    return make_tiny(tmp_path_factory.mktemp("tiny-bundles"))
