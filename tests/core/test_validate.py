import h5py
import numpy as np
import pytest

from graspdata.cli import main
from graspdata.validate import validate_file
from tests.factories import make_file


@pytest.fixture
def valid(tmp_path):
    return make_file(tmp_path / "v.h5", n=4)


def corrupt(path, fn):
    with h5py.File(path, "a") as h5:
        fn(h5)
    return validate_file(path)


def test_valid_file_passes(valid, capsys):
    assert validate_file(valid) == []
    assert main(["validate", str(valid), "--quiet"]) == 0
    assert "valid" in capsys.readouterr().out


@pytest.mark.parametrize("quality_mode", ["full", "center-third"])
def test_both_quality_modes_validate(tmp_path, quality_mode):
    assert validate_file(make_file(tmp_path / "q.h5", n=2, quality_mode=quality_mode)) == []


def _shift_param(h5):
    h5["grasps/params"][0, 0] += 3


def _bad_bin(h5):
    h5["grasps/angle_bin"][1] = (int(h5["grasps/angle_bin"][1]) + 7) % 180


def _bad_label(h5):
    q = h5["samples/quality"][2]
    q[0, 0] = 1 - q[0, 0]
    h5["samples/quality"][2] = q


def _bad_offsets(h5):
    h5["grasps/offsets"][2] = h5["grasps/offsets"][3] + 1


def _bad_split(h5):
    g = h5.create_group("splits/s")
    g["train"] = np.array([0, 1, 9])
    g["test"] = np.array([1])


def _holes(h5):
    d = h5["samples/depth_filled"][0]
    d[3, 3] = np.nan
    h5["samples/depth_filled"][0] = d


@pytest.mark.parametrize(
    ("fn", "expected"),
    [
        (_shift_param, "centre differs from corners"),
        (_bad_bin, "angle_bin differs from theta"),
        (_bad_label, "/samples/quality differs from the label"),
        (_bad_offsets, "/grasps/offsets: must start at 0 and never decrease"),
        (_bad_split, "index outside"),
        (_bad_split, "sample 1 is in both"),
        (_holes, "depth_filled has holes"),
        (lambda h5: h5.attrs.__setitem__("depth_kind", "disparity"), "depth_kind 'disparity'"),
        (lambda h5: h5.__delitem__("log"), "/log: missing"),
    ],
)
def test_violations_are_found(valid, fn, expected):
    problems = corrupt(valid, fn)
    assert any(expected in p for p in problems), problems


def test_validate_exit_code_lists_violations(valid, capsys):
    corrupt(valid, _bad_bin)
    assert main(["validate", str(valid), "--quiet"]) == 1
    assert "angle_bin differs" in capsys.readouterr().err


def test_annotation_shapes_are_checked(valid):
    def bad(h5):
        h5["annotations/reviewed"] = np.zeros(3, bool)
        h5["annotations/log/time"] = np.zeros(2)
        h5["annotations/log/action"] = np.zeros(1)

    problems = corrupt(valid, bad)
    assert any("/annotations/reviewed: shape (3,)" in p for p in problems)
    assert any("/annotations/log: its arrays differ" in p for p in problems)
