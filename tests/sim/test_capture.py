"""capture -> convert -> validate through the command line, shards, merge and bad capture folders."""

import json
import shutil

import numpy as np
import pytest

from graspdata.cli import main
from graspdata.errors import SampleError
from graspdata.format import GraspFile
from graspdata.info import file_info
from graspdata.rawcapture import read
from graspdata.sim.objects import CATALOG_VERSION
from graspdata.validate import validate_file

CAPTURE = ["capture", "--scenes", "4", "--seed", "3", "--size", "48", "64", "--candidates", "2", "--quiet"]


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """One 4-scene mixed capture (all kinds), made once for the module."""
    out = tmp_path_factory.mktemp("cap") / "full"
    assert main([*CAPTURE, "-o", str(out), "--workers", "1"]) == 0
    return out


def convert(src, out, *extra) -> int:
    return main(["convert", "sim", str(src), "-o", str(out), "--quiet", "--workers", "1", *extra])


def test_capture_convert_validate(capture, tmp_path):
    folders = sorted(p.name for p in capture.iterdir() if p.is_dir())
    assert folders == ["s3-000000-single", "s3-000001-multiple", "s3-000002-occluded", "s3-000003-cluttered"]
    assert convert(capture, tmp_path / "sim.h5") == 0
    assert validate_file(tmp_path / "sim.h5") == []
    with GraspFile(tmp_path / "sim.h5") as f:
        assert f.attrs["depth_kind"] == "camera_z" and f.image_size == (48, 64)
        assert f.h5["samples/instance_mask"].attrs["method"] == "simulator"
        sample = f.sample(1)
        grasps = json.loads((capture / folders[1] / "grasps.json").read_text())
        names = {o["id"]: o["name"] for o in grasps["objects"]}
        assert sample.id == "sim/s3-000001-multiple"
        assert sample.object_id == "+".join(sorted(names[k] for k in np.unique(sample.instance_mask) if k))
        assert np.isclose(sample.camera_K[0, 2], 31.5) and np.isclose(sample.camera_pose[2, 3], 0.7)
        assert set(sample.grasps.instance) <= set(names)
        assert np.array_equal(sample.grasps.score, [g["score"] for g in grasps["grasps"]])
        assert np.isnan(sample.depth).any() and np.isfinite(sample.depth_filled).all()
        assert f.sample(0).object_id.count("+") == 0


def test_shards_are_disjoint_and_reproduce_the_full_capture(capture, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*CAPTURE, "-o", str(a), "--shard", "0/2", "--workers", "2"]) == 0
    assert main([*CAPTURE, "-o", str(b), "--shard", "1/2", "--workers", "1"]) == 0
    assert sorted(p.name for p in a.iterdir() if p.is_dir()) == ["s3-000000-single", "s3-000002-occluded"]
    for folder in capture.iterdir():
        if folder.is_dir():
            shard = a if (a / folder.name).is_dir() else b
            for name in ("rgb.png", "depth.png", "mask.png", "grasps.json"):
                assert (shard / folder.name / name).read_bytes() == (folder / name).read_bytes()
    assert convert(a, tmp_path / "a.h5") == 0 and convert(b, tmp_path / "b.h5") == 0
    ab = tmp_path / "ab.h5"
    assert main(["merge", str(tmp_path / "a.h5"), str(tmp_path / "b.h5"), "-o", str(ab), "--quiet"]) == 0
    assert validate_file(ab) == []
    with GraspFile(ab) as f:
        assert sorted(f.ids) == sorted(f"sim/{p.name}" for p in capture.iterdir() if p.is_dir())
        assert any("merged from" in line for line in f.log())
    assert file_info(ab)["warnings"] == 0 and file_info(ab)["notes"] == 1  # a clean merge warns of nothing


@pytest.mark.parametrize(
    "bad", [["--size", "48", "0"], ["--hfov", "190"], ["--camera-height", "0"], ["--candidates", "-1"]]
)
def test_nonsense_settings_are_refused_in_one_line(bad, tmp_path, capsys):
    assert main([*CAPTURE, *bad, "-o", str(tmp_path / "cap")]) == 2
    err = capsys.readouterr().err
    assert bad[0] in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "cap").exists()


def test_capture_refuses_a_folder_of_another_capture(capture, capsys):
    assert main([*CAPTURE[:4], "4", *CAPTURE[5:], "-o", str(capture)]) == 2
    assert "capture.json" in capsys.readouterr().err


def test_bad_scene_folders_are_skipped_with_a_one_line_warning_and_fatal_under_strict(
    capture, tmp_path, capsys
):
    src = tmp_path / "bad"
    shutil.copytree(capture, src)
    (src / "s3-000000-single" / "mask.png").unlink()
    camera = src / "s3-000001-multiple" / "camera.json"
    camera.write_text(camera.read_text().replace('"K": [', '"K": [[1, 2], '))
    grasps = src / "s3-000002-occluded" / "grasps.json"
    lines = grasps.read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if '"cx"' in line)
    lines[row] = lines[row].replace('"opening": ', '"opening": -')
    grasps.write_text("\n".join(lines) + "\n")
    (src / "s3-000003-cluttered" / "scene.json").unlink()  # optional file
    assert convert(src, tmp_path / "bad.h5") == 0
    with GraspFile(tmp_path / "bad.h5") as f:
        log = f.log()
        assert f.ids == ["sim/s3-000002-occluded", "sim/s3-000003-cluttered"]
    assert any("s3-000000-single/mask.png: missing file" in line for line in log)
    assert any("s3-000001-multiple/camera.json" in line and "'K'" in line for line in log)
    assert any(f"grasps.json:{row + 1}: grasps[0] skipped" in line for line in log)
    assert convert(src, tmp_path / "strict.h5", "--strict") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mask.png" in err[0]
    assert not (tmp_path / "strict.h5").exists()


def test_invalid_json_names_the_line(capture, tmp_path):
    src = tmp_path / "json"
    shutil.copytree(capture / "s3-000000-single", src / "s3-000000-single")
    path = src / "s3-000000-single" / "grasps.json"
    lines = path.read_text().splitlines()
    lines[3] = lines[3].rstrip(",") + " oops,"
    path.write_text("\n".join(lines))
    assert convert(src, tmp_path / "x.h5") == 2  # no usable scene left
    with pytest.raises(SampleError, match=r"grasps\.json:4: invalid JSON"):
        read(src / "s3-000000-single")


def test_capture_json_records_the_renderer_and_a_resume_keeps_it(capture, capsys):
    record = json.loads((capture / "capture.json").read_text())
    assert record["renderer"] in ("egl", "tiny")  # "auto" resolved to what drew the scenes
    assert record["catalog"] == CATALOG_VERSION  # a folder of another catalogue is another capture
    for folder in capture.iterdir():
        if folder.is_dir():
            assert json.loads((folder / "scene.json").read_text())["renderer"] == record["renderer"]
    other = "tiny" if record["renderer"] == "egl" else "egl"
    assert main([*CAPTURE, "-o", str(capture), "--renderer", other]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "render" in err[0]


def test_convert_refuses_scenes_of_two_renderers_in_one_folder(capture, tmp_path, capsys):
    src = tmp_path / "mixed"
    shutil.copytree(capture, src)
    (src / "capture.json").unlink()  # scenes gathered from two captures
    scene = src / "s3-000002-occluded" / "scene.json"
    record = json.loads(scene.read_text())
    record["renderer"] = "tiny" if record["renderer"] == "egl" else "egl"
    scene.write_text(json.dumps(record))
    assert convert(src, tmp_path / "mixed.h5") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rendered with" in err[0] and "s3-000002-occluded" in err[0]
    assert not (tmp_path / "mixed.h5").exists()
    assert convert(capture, tmp_path / "one.h5") == 0
    with GraspFile(tmp_path / "one.h5") as f:
        source = f.attrs["sources"][0]
    assert source["renderer"] == json.loads((capture / "capture.json").read_text())["renderer"]
