import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tifffile

from graspdata.cli import main
from graspdata.convert import cornell
from graspdata.convert.engine import ConvertOptions
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.validate import validate_file
from tests.fake_cornell import (
    CAMERA,
    NEG,
    POS,
    SIZE,
    board,
    depth_image,
    object_box,
    rect_text,
    scene,
    write_dataset,
    write_pcd,
    write_png,
    write_sample,
)


def convert(src: Path, out: Path, strict: bool = False, **kw):
    return cornell.convert(src, out, ConvertOptions(workers=1, progress=False, strict=strict), **kw)


def cli(src: Path, out: Path, *extra: str) -> int:
    return main(["convert", "cornell", str(src), "-o", str(out), "--workers", "1", "--quiet", *extra])


def test_converts_numbered_folders_losslessly(tmp_path):
    src = write_dataset(tmp_path / "cornell", (100, 101), folder="01")
    write_sample(src / "02", 200, newline="\r\n")
    report = convert(src, tmp_path / "c.h5")
    assert (report.samples, report.skipped, report.warnings) == (3, 0, [])
    assert validate_file(report.path) == []
    with GraspFile(report.path) as f:
        assert f.ids == ["cornell/pcd0100", "cornell/pcd0101", "cornell/pcd0200"]
        assert f.attrs["depth_kind"] == "range"
        assert f.attrs["sources"] == [
            {
                "kind": "cornell",
                "root": str(src),
                "options": {
                    "depth": "range",
                    "z_txt": None,
                    "max_reprojection_error": 2.0,
                    "masks": "auto",
                    "background": None,
                },
            }
        ]
        assert f.h5["samples/instance_mask"].attrs["method"] == "support-segmentation"
        for i, number in enumerate((100, 101, 200)):
            g = f.grasps(i)
            assert np.array_equal(g.corners, np.concatenate([POS, NEG]).astype(np.float32))
            assert g.positive.tolist() == [True, True, False]
            assert g.score.tolist() == [1.0, 1.0, 0.0]
            assert (g.instance == 1).all()  # masked by the support-surface segmentation
            s = f.sample(i)
            assert s.source == str(src / ("02" if number == 200 else "01") / f"pcd{number:04d}r.png")
            assert s.object_id == ""
            assert np.array_equal(s.rgb, scene(number))
            assert np.array_equal(s.depth, depth_image(number))
            assert np.isnan(s.camera_K).all()


def test_flat_folder(tmp_path):
    report = convert(write_dataset(tmp_path / "flat", (5, 7), folder=None), tmp_path / "c.h5")
    with GraspFile(report.path) as f:
        assert f.ids == ["cornell/pcd0005", "cornell/pcd0007"]


def _nan_row(src):
    (src / "01/pcd0101cpos.txt").write_text(rect_text(POS).replace("324.877", "NaN", 1))


def _non_numeric(src):
    (src / "01/pcd0101cpos.txt").write_text(rect_text(POS).replace("324 ", "324,0 ", 1))


def _bad_count(src):
    (src / "01/pcd0101cpos.txt").write_text(rect_text(POS).rsplit("\n", 2)[0] + "\n")


def _truncate(name):
    def damage(src):
        path = src / "01" / name
        path.write_bytes(path.read_bytes()[:2000])

    return damage


def _remove(name):
    return lambda src: (src / "01" / name).unlink()


def _small_rgb(src):
    write_png(src / "01/pcd0101r.png", board((240, 320)))


def _small_depth(src):
    tifffile.imwrite(src / "01/pcd0101d.tiff", np.ones((240, 320), np.float32))


def _truncated_pcd(src):
    write_pcd(src / "01/pcd0101.txt", 101, step=16)
    path = src / "01/pcd0101.txt"
    path.write_text(path.read_text()[:-200])


def _empty_cpos(src):
    (src / "01/pcd0101cpos.txt").write_text("")


# damage to sample 101, whether the sample (not just a rectangle) is lost, what the warning says
BAD = {
    "nan corner": (_nan_row, False, "pcd0101cpos.txt:5: rectangle with NaN corner dropped"),
    "non-numeric line": (
        _non_numeric,
        False,
        "pcd0101cpos.txt:2: expected two numbers 'x y', got '309 324,0'",
    ),
    "line count": (_bad_count, True, "pcd0101cpos.txt: 7 coordinate lines, not a multiple of 4"),
    "truncated png": (_truncate("pcd0101r.png"), True, "pcd0101r.png: truncated PNG"),
    "truncated tiff": (_truncate("pcd0101d.tiff"), True, "pcd0101d.tiff: cannot decode depth tiff"),
    "truncated pcd": (_truncated_pcd, True, "pcd0101.txt: truncated point cloud"),
    "missing depth": (
        _remove("pcd0101d.tiff"),
        True,
        "missing depth (neither pcd0101.txt nor pcd0101d.tiff)",
    ),
    "missing rgb": (_remove("pcd0101r.png"), True, "pcd0101r.png: missing RGB image"),
    "missing cpos": (_remove("pcd0101cpos.txt"), True, "pcd0101cpos.txt: missing grasp rectangles file"),
    "empty cpos": (_empty_cpos, True, "pcd0101cpos.txt: no usable positive rectangle"),
    "rgb size": (_small_rgb, True, "pcd0101r.png: image is 240x320, expected 480x640"),
    "depth size": (_small_depth, True, "pcd0101d.tiff: image is 240x320, expected 480x640"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_skipped_and_logged_or_fatal_under_strict(tmp_path, case, capsys):
    damage, sample_lost, message = BAD[case]
    src = write_dataset(tmp_path / "cornell")
    damage(src)
    report = convert(src, tmp_path / "c.h5")
    assert len(report.warnings) == 1 and message in report.warnings[0]
    assert report.skipped == int(sample_lost)
    assert report.grasps == 9 - (3 if sample_lost else 1)
    with GraspFile(report.path) as f:
        assert f.log() == report.warnings
        assert ("cornell/pcd0101" in f.ids) != sample_lost
    assert cli(src, tmp_path / "strict.h5", "--strict") == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.endswith("(--strict)") and "\n" not in err
    assert not (tmp_path / "strict.h5").exists()


def test_missing_cneg_is_a_warning_only(tmp_path):
    src = write_dataset(tmp_path / "cornell", (100,), neg=None)
    report = convert(src, tmp_path / "c.h5")
    assert report.grasps == 2 and "pcd0100cneg.txt: missing" in report.warnings[0]


def test_missing_source_folder_and_empty_folder_are_fatal(tmp_path, capsys):
    assert cli(tmp_path / "nowhere", tmp_path / "c.h5") == 2
    assert "nowhere: no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert cli(tmp_path / "empty", tmp_path / "c.h5") == 2
    assert "no Cornell files" in capsys.readouterr().err
    assert not (tmp_path / "c.h5").exists()


def test_same_image_in_two_folders_is_fatal(tmp_path):
    src = write_dataset(tmp_path / "cornell", (100,))
    write_sample(src / "02", 100)
    with pytest.raises(GraspDataError, match="pcd0100 is in both"):
        convert(src, tmp_path / "c.h5")


def test_range_depth_from_the_point_cloud(tmp_path):
    src = write_dataset(tmp_path / "cornell", (100,), depth="both")
    truth = write_pcd(src / "01/pcd0100.txt", 100, step=4)
    report = convert(src, tmp_path / "c.h5")
    with GraspFile(report.path) as f:
        depth = f.sample(0).depth
    rows, cols = np.divmod(truth["index"], SIZE[1])
    assert np.allclose(depth[rows, cols], np.linalg.norm(truth["xyz"], axis=1) / 1000, rtol=1e-6)
    assert np.isnan(depth[1, 1])  # no point there: the pcd wins over the (hole-free) tiff


def test_camera_z_recovers_the_camera(tmp_path):
    src = write_dataset(tmp_path / "cornell", (100, 101), depth="pcd", newline="\r\n")
    truth = write_pcd(src / "01/pcd0100.txt", 100)
    report = convert(src, tmp_path / "c.h5", strict=True, depth="camera_z")
    assert report.warnings == [] and len(report.notes) == 2
    assert "pcd0100.txt: camera fit RMS reprojection error 0.00" in report.notes[0]
    assert validate_file(report.path) == []
    with GraspFile(report.path) as f:
        assert f.attrs["depth_kind"] == "camera_z"
        assert f.log() == report.notes
        s = f.sample(0)
        assert np.allclose(s.camera_K, CAMERA.K, atol=0.05)
        assert np.allclose(s.camera_pose, CAMERA.pose, atol=1e-4)
        assert s.extra["reprojection_error"] < 0.01
        rows, cols = np.divmod(truth["index"], SIZE[1])
        assert np.allclose(s.depth[rows, cols], truth["z"] / 1000, atol=1e-5)
        assert np.count_nonzero(np.isfinite(s.depth)) == len(truth["index"])


def test_poor_camera_fit_falls_back_to_range_for_the_whole_file(tmp_path):
    src = write_dataset(tmp_path / "cornell", (100,), depth="pcd")
    write_sample(src / "01", 101, depth="pcd", pixel_noise=4.0)
    report = convert(src, tmp_path / "c.h5", depth="camera_z")
    assert report.samples == 2 and report.notes == []
    assert "pcd0101.txt: camera fit RMS reprojection error" in report.warnings[0]
    assert "the whole file uses range" in report.warnings[0]
    with GraspFile(report.path) as f:
        assert f.attrs["depth_kind"] == "range"
        assert f.attrs["sources"][0]["options"]["depth_requested"] == "camera_z"
        assert f.log() == report.warnings
        assert np.isnan(f.sample(0).camera_K).all()
    accepted = convert(
        src, tmp_path / "loose.h5", depth="camera_z", max_reprojection_error=10.0, masks="none"
    )
    assert accepted.warnings == [] and len(accepted.notes) == 2
    assert cli(src, tmp_path / "strict.h5", "--depth", "camera_z", "--strict") == 2


def test_camera_z_without_point_clouds_falls_back(tmp_path):
    report = convert(write_dataset(tmp_path / "cornell", (100,)), tmp_path / "c.h5", depth="camera_z")
    assert "no point cloud" in report.warnings[0]
    with GraspFile(report.path) as f:
        assert f.attrs["depth_kind"] == "range"


def test_object_ids_from_z_txt(tmp_path, capsys):
    src = write_dataset(tmp_path / "cornell")
    (tmp_path / "z.txt").write_text("100 5 0.3 extra\r\n0101  7\n\n")
    report = convert(src, tmp_path / "c.h5", z_txt=tmp_path / "z.txt")
    with GraspFile(report.path) as f:
        assert [f.sample(i).object_id for i in range(3)] == ["5", "7", ""]
    (tmp_path / "z.txt").write_text("100 5\nbad\n")
    assert cli(src, tmp_path / "c2.h5", "--z-txt", str(tmp_path / "z.txt")) == 2
    assert "z.txt:2: expected 'IMAGE_NUMBER OBJECT_ID ...'" in capsys.readouterr().err


def test_instance_masks_by_background_subtraction(tmp_path):
    src = write_dataset(tmp_path / "cornell")
    write_png(src / "backgrounds/pcdb_0001r.png", np.roll(board(seed=7), 2, axis=1))
    write_png(src / "backgrounds/pcdb0002r.png", board(seed=8))
    (src / "backgroundMapping.txt").write_text("pcd0100r.png pcdb_0001r.png\r\npcd0101 pcdb0002\n")
    report = convert(src, tmp_path / "c.h5")
    assert report.warnings == [
        f"{src / '01/pcd0102r.png'}: not in backgroundMapping.txt; its mask comes from the support-surface "
        "segmentation"
    ]
    assert validate_file(report.path) == []
    with GraspFile(report.path) as f:
        method = f.h5["samples/instance_mask"].attrs["method"]
        assert method == "background-subtraction+support-segmentation"
        for i, number in enumerate((100, 101, 102)):
            s = f.sample(i)
            x0, y0, x1, y1 = object_box(number)
            assert s.instance_mask.max() == 1
            assert s.instance_mask[y0:y1, x0:x1].mean() > 0.99  # the segmentation rounds the box's corners
            assert np.count_nonzero(s.instance_mask) < 1.1 * (x1 - x0) * (y1 - y0)
            assert (s.grasps.instance == 1).all()


def test_mask_modes(tmp_path):
    """--masks none keeps no masks; support segments every image from its depth; a single --background
    plate masks every image by background subtraction."""
    src = write_dataset(tmp_path / "cornell")
    write_png(tmp_path / "plate.png", board(seed=8))
    for mode, extra, method in (
        ("none", {}, "none"),
        ("support", {}, "support-segmentation"),
        ("auto", {"background": tmp_path / "plate.png"}, "background-subtraction"),
    ):
        report = convert(src, tmp_path / f"{mode}.h5", masks=mode, **extra)
        with GraspFile(report.path) as f:
            assert f.h5["samples/instance_mask"].attrs["method"] == method
            for i, number in enumerate((100, 101, 102)):
                x0, y0, x1, y1 = object_box(number)
                m = f.sample(i).instance_mask
                assert m[y0:y1, x0:x1].mean() > 0.99 if mode != "none" else not m.any()
                assert np.count_nonzero(m) < 1.1 * (x1 - x0) * (y1 - y0)
    assert cli(src, tmp_path / "x.h5", "--background", str(tmp_path / "missing.png")) == 2


def test_interrupt_leaves_no_file(tmp_path, monkeypatch):
    src = write_dataset(tmp_path / "cornell")
    load = cornell.load
    calls = []

    def interrupted(task):
        calls.append(task)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return load(task)

    monkeypatch.setattr(cornell, "load", interrupted)
    with pytest.raises(KeyboardInterrupt):
        convert(src, tmp_path / "c.h5")
    assert list(tmp_path.glob("*c.h5*")) == []


def _open_for_writing(fifo: Path, proc: subprocess.Popen, timeout: float = 60) -> int:
    """Open a FIFO once the process under test has it open for reading (it then blocks in read())."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            return os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:  # ENXIO: no reader yet
            time.sleep(0.05)
    raise AssertionError("the conversion never reached the second sample")


def test_killed_command_leaves_no_file(tmp_path):
    """SIGTERM while the second sample is being read (its point cloud is a FIFO that stays empty)."""
    src = write_dataset(tmp_path / "cornell", (100,))
    write_sample(src / "01", 101, depth=None)
    fifo = src / "01/pcd0101.txt"
    os.mkfifo(fifo)
    out = tmp_path / "out" / "c.h5"
    command = [sys.executable, "-m", "graspdata", "convert", "cornell", str(src), "-o", str(out)]
    proc = subprocess.Popen([*command, "--workers", "1", "--quiet"], stderr=subprocess.PIPE, text=True)
    fd = _open_for_writing(fifo, proc)
    try:
        assert list(out.parent.glob(".c.h5.tmp-*")), "sample 100 should be in the temporary file"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        os.close(fd)
    assert proc.returncode == 143 and "terminated" in err
    assert list(out.parent.iterdir()) == []


@pytest.mark.realdata
def test_real_cornell_samples(realdata, tmp_path):
    src = realdata / "cornell"
    assert not (src / "backgroundMapping.txt").exists()  # the sample ships a plate but no mapping
    report = cornell.convert(src, tmp_path / "c.h5", ConvertOptions(workers=2, progress=False))
    assert (report.samples, report.skipped, report.warnings) == (20, 0, [])
    assert validate_file(report.path) == []
    with GraspFile(report.path) as f:
        assert f.attrs["depth_kind"] == "range"
        for i, sid in enumerate(f.ids):
            stem = src / "01" / sid.removeprefix("cornell/")
            g = f.grasps(i)
            pos = np.loadtxt(f"{stem}cpos.txt").reshape(-1, 4, 2)
            neg = np.loadtxt(f"{stem}cneg.txt").reshape(-1, 4, 2)
            assert g.positive.sum() == len(pos) and (~g.positive).sum() == len(neg)
            assert np.array_equal(g.corners, np.concatenate([pos, neg]).astype(np.float32))
            assert np.array_equal(f.read(i, ("depth",))["depth"], tifffile.imread(f"{stem}d.tiff"))
        assert json.loads(f.h5.attrs["sources"])[0]["kind"] == "cornell"


@pytest.mark.realdata
def test_real_background_plate_masks_the_objects(realdata, tmp_path):
    """With a mapping of all 20 images to the one shipped plate, the grasps lie on the found objects."""
    src = tmp_path / "cornell"
    src.mkdir()
    (src / "01").symlink_to(realdata / "cornell/01")
    (src / "backgrounds").symlink_to(realdata / "cornell/backgrounds")
    numbers = range(100, 120)
    (src / "backgroundMapping.txt").write_text("".join(f"pcd{n:04d} pcdb0002\n" for n in numbers))
    report = cornell.convert(src, tmp_path / "c.h5", ConvertOptions(workers=2, progress=False))
    assert report.warnings == []
    inside = []
    with GraspFile(report.path) as f:
        for i in range(len(f)):
            s = f.sample(i)
            area = np.count_nonzero(s.instance_mask)
            assert 500 < area < 0.1 * s.instance_mask.size
            cx, cy = np.rint(s.grasps.params[s.grasps.positive, :2]).astype(int).T
            inside.extend(s.instance_mask[cy, cx] == 1)
    assert np.mean(inside) > 0.9
