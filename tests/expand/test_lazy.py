"""--lazy: base images plus the rotation index; the reader returns the materialised arrays bit for bit."""

from __future__ import annotations

import pickle
import subprocess
import sys
import tracemalloc

import h5py
import numpy as np
import pytest

import graspdata.render
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.format import SAMPLE_FIELDS, GraspFile
from graspdata.validate import validate_file
from tests.expand.conftest import grow_lazy

CASES = {
    "scene": dict(scheme="scene-5deg", step=30.0),
    "scene-crop-size": dict(scheme="scene-5deg", step=45.0, center_crop=90, size=(64, 48)),
    "ynet": dict(scheme="ynet-1deg", step=15.0),
    "ynet-positive": dict(scheme="ynet-1deg", step=7.0, positive_only=True, crop_size=40, crop_margin=1.3),
    "ynet-raw": dict(scheme="ynet-1deg", step=60.0, compression="none"),
    "scene-lzf": dict(scheme="scene-5deg", step=120.0, compression="lzf"),
}


def same_sample(a, b) -> None:
    for name in SAMPLE_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, str):
            assert x == y, name
        else:
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), (a.id, name)
    assert a.extra.keys() == b.extra.keys()
    for name in a.extra:
        assert np.array_equal(a.extra[name], b.extra[name]), name
    for name in ("params", "corners", "positive", "instance", "score"):
        assert np.array_equal(getattr(a.grasps, name), getattr(b.grasps, name)), name


@pytest.mark.parametrize("case", CASES)
def test_lazy_reads_back_bit_identical_to_materialised(mixed_file, tmp_path, case):
    full, lazy = tmp_path / "full.h5", tmp_path / "lazy.h5"
    expand(mixed_file, full, ExpandOptions(**CASES[case], progress=False))
    expand(mixed_file, lazy, ExpandOptions(**CASES[case], lazy=True, progress=False))
    assert validate_file(full) == []
    assert validate_file(lazy) == []
    with GraspFile(full) as a, GraspFile(lazy) as b:
        assert a.lazy is None and b.lazy is not None
        assert len(a) == len(b) > 0 and a.ids == b.ids
        assert "rgb" not in b.h5["samples"] and b.h5["lazy/rgb"].shape[0] == 3  # one base per source
        for i in range(len(a)):
            same_sample(a.sample(i), b.sample(i))
        assert {k: v.tolist() for k, v in a.splits()["image-wise"].items()} == {
            k: v.tolist() for k, v in b.splits()["image-wise"].items()
        }
        assert a.log() == b.log()


def test_lazy_file_is_small_and_pickles_for_loader_workers(mixed_file, tmp_path):
    full, lazy = tmp_path / "full.h5", tmp_path / "lazy.h5"
    expand(mixed_file, full, ExpandOptions("ynet-1deg", progress=False))
    expand(mixed_file, lazy, ExpandOptions("ynet-1deg", lazy=True, progress=False))
    assert lazy.stat().st_size * 10 < full.stat().st_size
    with GraspFile(lazy) as f:
        f.sample(5)
        clone = pickle.loads(pickle.dumps(f))
        same_sample(clone.sample(700), f.sample(700))
        assert f.read(3, ("rgb", "quality", "id"))["id"] == f.ids[3]


def test_validate_reports_a_broken_lazy_index(mixed_file, tmp_path):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("scene-5deg", step=90.0, lazy=True, progress=False))
    import h5py

    with h5py.File(lazy, "a") as h5:
        h5["lazy/base"][0] = 9
    assert any("/lazy/base" in p for p in validate_file(lazy))


def test_a_reader_holds_no_table_that_grows_with_the_samples(mixed_file, tmp_path):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("ynet-1deg", step=45.0, crop_size=24, lazy=True, progress=False))
    with GraspFile(lazy) as f:
        want, m = f.read(5, ("rgb", "quality")), len(f)
    grow_lazy(lazy, 200_000)  # an index of 200k samples: 17 MB of maps, bases and grasps
    tracemalloc.start()
    try:
        with GraspFile(lazy) as f:
            assert len(f) == 200_000
            for i in (5, 5 + m * (100_000 // m), 5 + m * (199_000 // m)):
                got = f.read(i, ("rgb", "quality"))
                assert all(np.array_equal(got[k], want[k]) for k in want)
            _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4e6


@pytest.mark.parametrize("scheme", ["ynet-1deg", "scene-5deg"])
def test_validate_checks_lazy_labels_against_the_source_file(mixed_file, tmp_path, scheme):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions(scheme, step=45.0, lazy=True, progress=False))
    assert validate_file(lazy) == []
    with h5py.File(lazy, "a") as h5:  # every map shifted by 3 px: grasps and images no longer match
        matrix = h5["lazy/matrix"][:]
        matrix[:, 0, 2] += 3.0
        h5["lazy/matrix"][:] = matrix
    problems = validate_file(lazy)
    assert any(
        "quality differs from the source file's grasps moved through /lazy/matrix" in p for p in problems
    )


def test_validate_checks_lazy_bases_against_the_source_file(mixed_file, tmp_path):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("ynet-1deg", step=45.0, lazy=True, progress=False))
    with h5py.File(lazy, "a") as h5:
        h5["lazy/rgb"][1, 40:80, 40:80] = 128
    assert any("base rgb differs from the source file's" in p for p in validate_file(lazy))


def test_validate_checks_lazy_rendering_against_a_whole_base_warp(mixed_file, tmp_path, monkeypatch):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("ynet-1deg", step=30.0, lazy=True, progress=False))
    monkeypatch.setattr(graspdata.render, "_MARGIN", -8)  # a window too small for its output
    problems = validate_file(lazy)
    assert any("rendered rgb differs from the base warped by /lazy/matrix" in p for p in problems)


def test_the_reader_renders_lazy_files_without_the_expansion_package(mixed_file, tmp_path):
    lazy = tmp_path / "lazy.h5"
    expand(mixed_file, lazy, ExpandOptions("scene-5deg", step=90.0, lazy=True, progress=False))
    code = (
        "import sys; from graspdata.format import GraspFile; "
        f"f = GraspFile({str(lazy)!r}); f.sample(1); f.read(2, ('rgb', 'quality')); "
        "print(sorted(m for m in sys.modules if m.startswith('graspdata.expand')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
