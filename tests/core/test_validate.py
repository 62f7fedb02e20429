import cv2
import h5py
import numpy as np
import pytest

from graspdata.cli import main
from graspdata.geometry import angle_bin, params_to_corners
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


def old_fillpoly_maps(params: np.ndarray, positive: np.ndarray, size: tuple[int, int], mode: str):
    """The label maps as graspkit drew them before the exact rule: cv2.fillPoly, 4 sub-pixel bits."""
    quality, angle, width = np.zeros(size, np.uint8), np.full(size, 255, np.uint8), np.zeros(size, np.float16)
    params = np.asarray(params, np.float64)[positive]
    drawn = params.copy()
    drawn[:, 3] /= 3 if mode == "center-third" else 1
    for corners, p in zip(params_to_corners(drawn), params, strict=True):
        patch = np.zeros(size, np.uint8)
        cv2.fillPoly(patch, [np.rint(corners * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        covered = patch.astype(bool)
        quality[covered], angle[covered], width[covered] = 1, angle_bin(p[2]), p[3]
    return quality, angle, width


def test_files_with_the_old_fillpoly_maps_are_reported(valid):
    def redraw(h5):
        offsets, params, positive = h5["grasps/offsets"][:], h5["grasps/params"][:], h5["grasps/positive"][:]
        size = tuple(h5.attrs["image_size"])
        for i in range(len(offsets) - 1):
            lo, hi = offsets[i : i + 2]
            maps = old_fillpoly_maps(params[lo:hi], positive[lo:hi], size, "full")
            for name, value in zip(("quality", "angle", "width"), maps, strict=True):
                h5[f"samples/{name}"][i] = value

    problems = corrupt(valid, redraw)
    flagged = {p.split(":")[0] for p in problems if "/samples/quality differs from the label" in p}
    assert len(flagged) == 4, problems  # every sample: fillPoly paints boundary pixels outside the rule


def _set_sources(value):
    return lambda h5: h5.attrs.__setitem__("sources", value)


@pytest.mark.parametrize(
    ("fn", "expected"),
    [
        (lambda h5: h5.attrs.__delitem__("sources"), "/: missing attribute 'sources'"),
        (_set_sources('[{"kind": "cornell", "root": '), "/: sources is not valid JSON"),
        (_set_sources('{"kind": "cornell"}'), "/: sources must be a JSON list, not dict"),
        (_set_sources('[{"root": "/data"}]'), "/: sources[0] must be an object with a 'kind' string"),
        (_set_sources(3), "/: sources must be JSON text, not int"),
        (lambda h5: h5.attrs.__delitem__("angle_bins"), "/: missing attribute 'angle_bins'"),
        (lambda h5: h5.attrs.__setitem__("created", "yesterday"), "/: created 'yesterday' is not a UTC ISO"),
        (lambda h5: h5.attrs.__setitem__("created", "2024-05-01T12:00:00"), "is not a UTC ISO 8601 time"),
        (lambda h5: h5.attrs.__setitem__("producer", ""), "/: producer must be a non-empty string"),
        (lambda h5: h5.attrs.__setitem__("image_size", [96, 0]), "/: image_size must be [H, W]"),
        (lambda h5: h5.attrs.__delitem__("image_size"), "/: missing attribute 'image_size'"),
        (
            lambda h5: h5["samples/depth"].attrs.__setitem__("units", "mm"),
            "/samples/depth: attribute 'units'",
        ),
        (lambda h5: h5["samples/instance_mask"].attrs.__delitem__("method"), "attribute 'method' is None"),
        (lambda h5: h5["grasps/instance"].__setitem__(0, -3), "/grasps 0: instance below -1"),
        (
            lambda h5: h5.create_dataset("annotations/note", data=np.zeros(4)),
            "/annotations/note: dtype float64",
        ),
    ],
)
def test_root_and_attribute_violations_are_listed(valid, capsys, fn, expected):
    """Each is a listed violation (exit 1), never a traceback."""
    problems = corrupt(valid, fn)
    assert any(expected in p for p in problems), problems
    assert main(["validate", str(valid), "--quiet"]) == 1
    assert expected in capsys.readouterr().err
