import numpy as np
import pytest

from graspdata.cli import main
from graspdata.format import GraspFile, GraspWriter
from graspdata.validate import validate_file
from tests.factories import make_file, make_sample


def test_merge_reads_lazy_inputs(tmp_path):
    base = make_file(tmp_path / "base.h5", n=2)
    lazy = tmp_path / "lazy.h5"
    expand = [
        "expand",
        str(base),
        "--scheme",
        "scene-5deg",
        "--step",
        "90",
        "--lazy",
        "-o",
        str(lazy),
        "--quiet",
    ]
    assert main(expand) == 0
    assert main(["merge", str(lazy), str(base), "-o", str(tmp_path / "m.h5"), "--quiet"]) == 0
    assert validate_file(tmp_path / "m.h5") == []
    with GraspFile(tmp_path / "m.h5") as f:
        assert len(f) == 2 * 4 + 2


def _base(path, first: int):
    """A plain file of two samples with ids from `first`, and a 2-fold image split."""
    with GraspWriter(path, (96, 128), depth_kind="camera_z", sources=[{"kind": "test", "root": "mem"}]) as w:
        for i in range(first, first + 2):
            w.append(make_sample(i).complete())
    assert main(["split", str(path), "--kind", "image", "--folds", "2", "--seed", "0"]) == 0
    return path


def _input(tmp_path, k: int, kind: str):
    base = _base(tmp_path / f"base{k}.h5", first=10 * k)
    if kind == "plain":
        return base
    lazy = tmp_path / f"lazy{k}.h5"
    args = ["expand", str(base), "--scheme", "scene-5deg", "--step", "90", "--lazy", "-o", str(lazy)]
    assert main([*args, "--quiet"]) == 0
    with GraspFile(lazy) as f:
        assert f.lazy is not None and f.splits()  # a lazy input with splits of its own
    return lazy


def _same_sample(got, want, extras) -> None:
    for name in ("rgb", "depth", "depth_filled", "instance_mask", "quality", "angle", "width"):
        assert np.array_equal(getattr(got, name), getattr(want, name), equal_nan=True), name
    for name in ("camera_K", "camera_pose"):
        assert np.array_equal(getattr(got, name), getattr(want, name), equal_nan=True), name
    assert (got.id, got.object_id, got.source) == (want.id, want.object_id, want.source)
    for name in ("params", "corners", "positive", "instance", "score"):
        assert np.array_equal(getattr(got.grasps, name), getattr(want.grasps, name)), name
    assert set(got.extra) == extras
    for name in extras:
        assert np.array_equal(got.extra[name], want.extra[name]), name


@pytest.mark.parametrize("kinds", [("lazy", "lazy"), ("lazy", "plain"), ("plain", "plain")])
def test_merge_keeps_every_sample_of_lazy_and_plain_inputs(tmp_path, kinds):
    inputs = [_input(tmp_path, k, kind) for k, kind in enumerate(kinds)]
    out = tmp_path / "merged.h5"
    assert main(["merge", *map(str, inputs), "-o", str(out), "--quiet"]) == 0
    assert validate_file(out) == []
    want = []
    for path in inputs:
        with GraspFile(path) as f:
            want += list(f)
    extras = set.intersection(*(set(s.extra) for s in want))
    with GraspFile(out) as f:
        assert "lazy" not in f.attrs and "lazy" not in f.h5 and f.lazy is None  # a plain file
        assert f.splits() == {}  # indices changed: dropped, and said so
        assert any("splits dropped by merge" in line for line in f.log())
        assert any("lazy inputs written out in full" in line for line in f.log()) == ("lazy" in kinds)
        got = list(f)
    assert [s.id for s in got] == [s.id for s in want]
    for g, w in zip(got, want, strict=True):
        _same_sample(g, w, extras)
