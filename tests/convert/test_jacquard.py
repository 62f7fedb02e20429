"""The Jacquard converter on synthetic folders (every quirk and bad case) and on the real samples."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile

from graspdata.cli import main
from graspdata.format import GraspFile
from graspdata.geometry import angle_diff

OBJECT_ID = "3f2c9b0e8d7a6c5b4e3d2c1b0a9f8e7"  # 31 characters: do not assume ShapeNet's 32
OTHER_ID = "c0ffee"
SIZE = (48, 64)
ROWS = [  # x;y;theta;opening;jaw, the first two repeat x;y;theta;opening with different jaws
    (30.5, 20.25, 30.0, 20.0, 5.0),
    (30.5, 20.25, 30.0, 20.0, 10.0),
    (12.0, 30.0, -45.0, 12.5, 4.0),
    (40.0, 24.0, 100.0, 16.0, 6.0),
]
Writer = Callable[..., str]


def rows_text(rows, newline: str = "\r\n") -> str:
    return "".join(";".join(f"{v:g}" for v in row) + newline for row in rows)


def depth_image(size, holes: bool) -> np.ndarray:
    h, w = size
    depth = np.linspace(0.6, 0.7, h * w, dtype=np.float32).reshape(h, w)
    if holes:
        depth[::7, ::5] = -1.0
        depth[3, 3] = 0.0
    return depth


def rgb_image(size) -> np.ndarray:
    h, w = size
    return np.random.default_rng(h * w).integers(0, 255, (h, w, 3), dtype=np.uint8)


@pytest.fixture
def write_sample(tmp_path: Path) -> Writer:
    """Factory: writes the five files of one Jacquard sample, returns its stem '<dir>/<view>_<id>'."""

    def write(
        view: int = 0,
        object_id: str = OBJECT_ID,
        *,
        root: Path | None = None,
        rows=ROWS,
        newline: str = "\r\n",
        rgb: np.ndarray | None = None,
        folder: bool = True,
    ) -> str:
        base = (root or tmp_path / "src") / (object_id if folder else "")
        base.mkdir(parents=True, exist_ok=True)
        stem = str(base / f"{view}_{object_id}")
        rgb = rgb_image(SIZE) if rgb is None else rgb
        mask = np.zeros(rgb.shape[:2], np.uint8)
        mask[10:30, 20:40] = 255
        cv2.imwrite(stem + "_RGB.png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        cv2.imwrite(stem + "_mask.png", mask)
        tifffile.imwrite(stem + "_perfect_depth.tiff", depth_image(rgb.shape[:2], False), compression="lzw")
        tifffile.imwrite(stem + "_stereo_depth.tiff", depth_image(rgb.shape[:2], True), compression="lzw")
        Path(stem + "_grasps.txt").write_bytes(rows_text(rows, newline).encode())
        return stem

    return write


def convert(src: Path, out: Path, *flags: str) -> int:
    return main(["convert", "jacquard", str(src), "-o", str(out), "--workers", "1", "--quiet", *flags])


def test_every_row_kept_with_theta_negated(write_sample: Writer, tmp_path: Path) -> None:
    write_sample(0, newline="\r\n")
    write_sample(1, newline="\n")
    stem = write_sample(0, OTHER_ID, rows=ROWS[:1])
    out = tmp_path / "out.h5"
    assert convert(tmp_path / "src", out) == 0
    with GraspFile(out) as f:
        assert f.ids == [f"jacquard/0_{OBJECT_ID}", f"jacquard/1_{OBJECT_ID}", f"jacquard/0_{OTHER_ID}"]
        assert f.attrs["depth_kind"] == "camera_z"
        source = f.attrs["sources"][0]
        assert source["kind"] == "jacquard"
        assert source["options"] == {"depth": "perfect"}
        assert f.h5["samples/instance_mask"].attrs["method"] == "dataset-mask"
        assert f.log() == []
        for i in (0, 1):
            g = f.grasps(i)
            expected = np.array(ROWS, np.float64)
            expected[:, 2] = np.mod(-np.deg2rad(expected[:, 2]), np.pi)
            np.testing.assert_allclose(g.params, expected, rtol=1e-6, atol=1e-5)
            assert g.positive.all() and (g.score == 1).all() and (g.instance == 1).all()
        s = f.sample(2)
        assert s.object_id == OTHER_ID
        assert s.source == stem + "_RGB.png"
        assert set(np.unique(s.instance_mask)) == {0, 1}
        assert s.instance_mask[10:30, 20:40].all()
        np.testing.assert_array_equal(s.depth, depth_image(SIZE, False))
        np.testing.assert_array_equal(s.rgb, rgb_image(SIZE))


def test_stereo_holes_become_nan(write_sample: Writer, tmp_path: Path) -> None:
    write_sample(0)
    out = tmp_path / "out.h5"
    assert convert(tmp_path / "src", out, "--depth", "stereo") == 0
    with GraspFile(out) as f:
        s = f.sample(0)
        assert f.attrs["sources"][0]["options"] == {"depth": "stereo"}
    raw = depth_image(SIZE, True)
    holes = raw <= 0
    assert np.isnan(s.depth[holes]).all()
    np.testing.assert_array_equal(s.depth[~holes], raw[~holes])
    assert np.isfinite(s.depth_filled).all()


def test_files_directly_in_source_folder(write_sample: Writer, tmp_path: Path) -> None:
    write_sample(2, folder=False)
    write_sample(10, folder=False)
    (tmp_path / "src" / f"._2_{OBJECT_ID}_RGB.png").write_bytes(b"macOS resource fork")
    out = tmp_path / "out.h5"
    assert convert(tmp_path / "src", out) == 0
    with GraspFile(out) as f:
        assert f.ids == [f"jacquard/10_{OBJECT_ID}", f"jacquard/2_{OBJECT_ID}"]  # sorted paths
        assert f.log() == []  # the hidden file is not a sample


def bar_image(centre: tuple[float, float], theta_jacquard_deg: float) -> np.ndarray:
    """A white bar along the closing axis, drawn with Jacquard's convention: angle measured with v down."""
    rgb = np.zeros((128, 160, 3), np.uint8)
    t = np.deg2rad(theta_jacquard_deg)
    d = 40 * np.array([np.cos(t), np.sin(t)])  # (du, dv) in image coordinates, v down
    c = np.array(centre)
    p0, p1 = np.rint(c - d).astype(int), np.rint(c + d).astype(int)
    cv2.line(rgb, tuple(map(int, p0)), tuple(map(int, p1)), (255, 255, 255), 3)
    return rgb


def ccw_axis_angle(gray: np.ndarray) -> float:
    """Orientation of the bright blob from image moments, counter-clockwise on screen, in [0, pi)."""
    m = cv2.moments((gray > 127).astype(np.uint8), binaryImage=True)
    clockwise = 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])  # from +u toward +v (down)
    return float(np.mod(-clockwise, np.pi))


@pytest.mark.parametrize("theta_jacquard", [30.0, 100.0, -60.0, 160.0])
def test_theta_sign_matches_image_content(write_sample: Writer, tmp_path: Path, theta_jacquard) -> None:
    """The negation reaches the file. The bar is drawn by the convention it checks, so this cannot tell a
    wrong convention: tests/test_conventions_realdata.py checks it against real objects."""
    centre = (80.0, 64.0)
    write_sample(0, rgb=bar_image(centre, theta_jacquard), rows=[(*centre, theta_jacquard, 40.0, 10.0)])
    out = tmp_path / "out.h5"
    assert convert(tmp_path / "src", out) == 0
    with GraspFile(out) as f:
        rgb = f.read(0, ("rgb",))["rgb"]
        params = f.grasps(0).params[0]
    axis = ccw_axis_angle(rgb[..., 0])
    assert np.degrees(angle_diff(axis, params[2])) < 2.0
    assert np.degrees(angle_diff(axis, np.deg2rad(theta_jacquard))) > 10.0  # the raw value would be wrong


def _corrupt_png(stem: str, part: str) -> str:
    path = Path(stem + part)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"not really" * 8)
    return path.name


def _truncate(stem: str, part: str) -> str:
    path = Path(stem + part)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path.name


def _remove(stem: str, part: str) -> str:
    path = Path(stem + part)
    path.unlink()
    return path.name


def _resize(stem: str, part: str) -> str:
    path = Path(stem + part)
    if part.endswith(".tiff"):
        tifffile.imwrite(path, depth_image((SIZE[0], SIZE[1] + 1), False), compression="lzw")
    else:
        cv2.imwrite(str(path), np.zeros((SIZE[0] + 2, SIZE[1]), np.uint8))
    return path.name


def _empty(stem: str, part: str) -> str:
    path = Path(stem + part)
    path.write_bytes(b"\r\n")
    return path.name


SAMPLE_CASES = {
    "corrupt RGB": (_corrupt_png, "_RGB.png", "corrupt or truncated PNG"),
    "truncated RGB": (_truncate, "_RGB.png", "corrupt or truncated PNG"),
    "corrupt mask": (_corrupt_png, "_mask.png", "corrupt or truncated PNG"),
    "truncated depth": (_truncate, "_perfect_depth.tiff", "corrupt or truncated TIFF"),
    "missing depth": (_remove, "_perfect_depth.tiff", "missing file"),
    "missing mask": (_remove, "_mask.png", "missing file"),
    "missing RGB": (_remove, "_RGB.png", "missing file"),
    "missing grasps": (_remove, "_grasps.txt", "missing file"),
    "empty grasps": (_empty, "_grasps.txt", "empty grasps file"),
    "depth size": (_resize, "_perfect_depth.tiff", "the RGB is (48, 64)"),
    "mask size": (_resize, "_mask.png", "the RGB is (48, 64)"),
}


def _assert_strict_fails(src: Path, out: Path, capsys, needle: str) -> None:
    capsys.readouterr()
    assert convert(src, out, "--strict") == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and needle in err and "--strict" in err
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}.tmp-*"))


@pytest.mark.parametrize("case", SAMPLE_CASES)
def test_bad_sample_skipped_and_logged(write_sample: Writer, tmp_path: Path, capsys, case: str) -> None:
    spoil, part, message = SAMPLE_CASES[case]
    write_sample(0)
    name = spoil(write_sample(1), part)
    src, out = tmp_path / "src", tmp_path / "out.h5"
    assert convert(src, out) == 0
    with GraspFile(out) as f:
        assert f.ids == [f"jacquard/0_{OBJECT_ID}"]
        log = f.log()
    assert len(log) == 1
    assert name in log[0] and message in log[0]
    _assert_strict_fails(src, tmp_path / "strict.h5", capsys, name)


ROW_CASES = {
    "too few fields": ("1;2;3;4", "4 fields, expected 5"),
    "too many fields": ("1;2;3;4;5;6", "6 fields, expected 5"),
    "non-numeric": ("1;2;abc;4;5", "non-numeric theta"),
    "nan": ("1;2;3;nan;5", "non-numeric opening"),
    "comment-like": ("# 1;2;3;4;5", "non-numeric x"),
    "zero opening": ("1;2;3;0;5", "opening and jaw must be > 0"),
}


@pytest.mark.parametrize("case", ROW_CASES)
def test_bad_row_skipped_and_logged(write_sample: Writer, tmp_path: Path, capsys, case: str) -> None:
    row, message = ROW_CASES[case]
    stem = write_sample(0)
    path = Path(stem + "_grasps.txt")
    lines = rows_text(ROWS).splitlines()
    path.write_text("\r\n".join([*lines[:2], row, *lines[2:]]) + "\r\n")
    src, out = tmp_path / "src", tmp_path / "out.h5"
    assert convert(src, out) == 0
    with GraspFile(out) as f:
        assert len(f.grasps(0)) == len(ROWS)
        log = f.log()
    assert len(log) == 1
    assert log[0].startswith(f"{path}:3: {message}") and log[0].endswith("; row skipped")
    _assert_strict_fails(src, tmp_path / "strict.h5", capsys, f"{path.name}:3:")


def test_no_valid_row_skips_sample(write_sample: Writer, tmp_path: Path) -> None:
    write_sample(0)
    stem = write_sample(1)
    Path(stem + "_grasps.txt").write_text("\n1;2\nx;y;z;w;v\n")
    out = tmp_path / "out.h5"
    assert convert(tmp_path / "src", out) == 0
    with GraspFile(out) as f:
        assert len(f) == 1
        assert f.log() == [
            f"{stem}_grasps.txt:2: no valid grasp row (first: 2 fields, expected 5 "
            "(x;y;theta;opening;jaw)); sample skipped"
        ]


def test_missing_source_folder_is_fatal(tmp_path: Path, capsys) -> None:
    assert convert(tmp_path / "nowhere", tmp_path / "out.h5") == 2
    assert "no such source folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert convert(tmp_path / "empty", tmp_path / "out.h5") == 2
    assert "no Jacquard samples" in capsys.readouterr().err
    assert not (tmp_path / "out.h5").exists()


@pytest.mark.realdata
def test_real_samples(realdata: Path, tmp_path: Path) -> None:
    from graspdata.validate import validate_file

    src = realdata / "jacquard"
    rgbs = sorted(src.rglob("*_RGB.png"))
    rows = sum(
        sum(1 for line in p.read_text().splitlines() if line.strip()) for p in src.rglob("*_grasps.txt")
    )
    out = tmp_path / "jacquard.h5"
    assert main(["convert", "jacquard", str(src), "-o", str(out), "--workers", "2", "--quiet"]) == 0
    with GraspFile(out) as f:
        assert len(f) == len(rgbs)
        assert int(f.h5["grasps/offsets"][-1]) == rows
        assert f.log() == []
        objects = {o.decode() if isinstance(o, bytes) else o for o in f.h5["samples/object_id"][:]}
        assert objects == {p.parent.name for p in rgbs}
        assert json.dumps(f.attrs["sources"])
    assert validate_file(out) == []
    assert main(["split", str(out), "--kind", "object", "--folds", str(len(objects)), "--seed", "0"]) == 0
    with GraspFile(out) as f:
        folds = f.splits()[f"object-{len(objects)}fold-seed0"]
        ids = np.array([o.decode() for o in f.h5["samples/object_id"][:]])
    assert sorted(np.concatenate(list(folds.values())).tolist()) == list(range(len(rgbs)))
    assert all(len(set(ids[index])) == 1 for index in folds.values())  # one object per fold
    assert validate_file(out) == []


@pytest.mark.realdata
def test_real_depth_is_camera_z(realdata: Path) -> None:
    """The table around the object is a plane: 1/depth is affine in (u, v) only if depth is camera z."""
    path = next(iter(sorted((realdata / "jacquard").rglob("*_perfect_depth.tiff"))))
    depth = tifffile.imread(path).astype(np.float64)
    mask = cv2.imread(str(path).replace("perfect_depth.tiff", "mask.png"), cv2.IMREAD_GRAYSCALE)
    table = (cv2.dilate(mask, np.ones((31, 31), np.uint8)) == 0) & (depth > 0)
    v, u = np.nonzero(table)
    a = np.column_stack([u, v, np.ones_like(u)]).astype(np.float64)

    def plane_residual(z: np.ndarray) -> float:
        coef, *_ = np.linalg.lstsq(a, 1 / z, rcond=None)
        return float(np.sqrt(np.mean((1 / z - a @ coef) ** 2)) * np.mean(z))

    r = depth[v, u]
    h, w = depth.shape
    as_range = r / np.sqrt(1 + ((u - w / 2 + 0.5) / 2000) ** 2 + ((v - h / 2 + 0.5) / 2000) ** 2)
    assert plane_residual(r) < 2e-4
    assert plane_residual(as_range) > 20 * plane_residual(r)


def test_damaged_tiff_adds_no_tifffile_log_lines(tmp_path: Path, caplog) -> None:
    """The one-line SampleError is all the user sees: tifffile's own log records are silenced."""
    from graspdata.convert.jacquard import read_depth
    from graspdata.errors import SampleError

    path = tmp_path / "0_x_perfect_depth.tiff"
    tifffile.imwrite(path, np.ones((64, 64), np.float32), compression="lzw")
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(SampleError):
        read_depth(path)
    assert [r.getMessage() for r in caplog.records if r.name == "tifffile"] == []
