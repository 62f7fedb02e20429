"""Hand-eye calibration in simulation: the solvers, the whole procedure, CALIB.json and `grasp-eval calibrate`."""

import json

import numpy as np
import pytest

from evaluate import calibration
from evaluate.calibration import (
    Settings,
    View,
    calibrate,
    load_calibration,
    pose_error,
    solve,
    write_calibration,
)
from evaluate.cli import build_parser, main
from graspdata.errors import GraspDataError
from graspdata.sim import marker
from graspdata.sim.camera import Camera, CameraConfig

# Import every grasp-eval command (torchvision, hence triton) before any EGL World exists: loading triton's
# LLVM after the EGL plugin's Mesa crashes the process (docs/sim-eval.md); the other order is fine.
build_parser()

WORKING = ("park", "horaud", "andreff", "daniilidis")  # Tsai is singular for this camera (docs/sim-eval.md)
SMALL = ["--size", "240", "320"]


def exact_views(camera: Camera, n: int) -> list[View]:
    """Views whose marker poses are the simulator's truth (no rendering, no detection)."""
    rng = np.random.default_rng(0)
    views = []
    for _ in range(n):
        gripper = calibration.sample_pose(camera, rng)
        views.append(
            View(gripper, np.linalg.inv(camera.pose) @ marker.marker_pose(gripper), np.zeros((4, 2)))
        )
    return views


def test_every_solver_recovers_the_camera_from_exact_views_except_tsai_at_180_degrees():
    jittered = Camera.from_config(CameraConfig().jittered(), np.random.default_rng(1))
    for name in calibration.SOLVERS:
        mm, deg = pose_error(solve(exact_views(jittered, 8), name), jittered.pose)
        assert mm < 1e-6 and deg < 1e-4, name
    nominal = Camera.from_config(CameraConfig())  # exactly 180 degrees from the base frame
    for name in WORKING:
        assert pose_error(solve(exact_views(nominal, 8), name), nominal.pose)[0] < 1e-6, name
    assert pose_error(solve(exact_views(nominal, 8), "tsai"), nominal.pose)[0] > 10


def test_sampled_poses_put_the_marker_in_view_facing_the_camera():
    camera = Camera.from_config(CameraConfig())
    for view in exact_views(camera, 20):
        u, v, _ = camera.project(marker.corners_in_world(view.gripper)).T
        assert (u > 0).all() and (u < 639).all() and (v > 0).all() and (v < 479).all()
        normal_in_camera = view.marker[:3, 2]
        to_camera = -view.marker[:3, 3] / np.linalg.norm(view.marker[:3, 3])
        tilt = np.degrees(np.arccos(normal_in_camera @ to_camera))
        assert calibration.TILT_DEG[0] - 1e-6 <= tilt <= calibration.TILT_DEG[1] + 1e-6


def test_calibration_from_rendered_views_is_within_a_few_mm_and_a_fraction_of_a_degree():
    result = calibrate(Settings(poses=10, seed=0))
    truth = np.asarray(result["truth"])
    assert np.allclose(truth, Camera.from_config(CameraConfig()).pose)
    for name in ("park", "horaud", "daniilidis"):
        row = result["solvers"][name]
        assert row["error_mm"] < 3.0 and row["error_deg"] < 0.5, (name, row)
        assert pose_error(np.asarray(row["camera_to_world"]), truth)[0] == pytest.approx(row["error_mm"])
    chosen = result["solver"]
    assert result["camera_to_world"] == result["solvers"][chosen]["camera_to_world"]
    assert chosen == min(result["solvers"], key=lambda n: result["solvers"][n]["spread_mm"])
    assert len(result["views"]) == 10 and result["settings"]["poses"] == 10


def test_pixel_noise_makes_the_estimate_worse():
    clean = calibrate(Settings(poses=8, seed=1, camera=CameraConfig(width=320, height=240)))
    noisy = calibrate(Settings(poses=8, noise=2.0, seed=1, camera=CameraConfig(width=320, height=240)))
    assert noisy["solvers"]["park"]["error_mm"] > clean["solvers"]["park"]["error_mm"]
    assert noisy["solvers"]["park"]["spread_mm"] > clean["solvers"]["park"]["spread_mm"]


def test_load_calibration_reads_what_write_calibration_wrote(tmp_path):
    pose = Camera.from_config(CameraConfig()).pose
    record = {"format": calibration.FORMAT, "version": 1, "camera_to_world": pose.tolist()}
    write_calibration(tmp_path / "calib.json", record)
    assert np.array_equal(load_calibration(tmp_path / "calib.json"), pose)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "no such calibration file"),
        ('{"format": "graspkit-calibration",\n "version": 1,,}', ":2: is not valid JSON"),
        ('{"camera_to_world": []}', "is not a calibration file"),
        ('{"format": "graspkit-calibration", "version": 9}', "version 9 is not supported"),
        (
            '{"format": "graspkit-calibration", "version": 1, "camera_to_world": [[1, 0], [0, 1]]}',
            "4x4 matrix",
        ),
        ('{"format": "graspkit-calibration", "version": 1, "camera_to_world": "eye"}', "4x4 matrix"),
        (
            '{"format": "graspkit-calibration", "version": 1, '
            '"camera_to_world": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}',
            "not a rigid transform",
        ),
    ],
)
def test_a_bad_calibration_file_is_one_line_naming_it(tmp_path, text, message):
    path = tmp_path / "calib.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(GraspDataError) as err:
        load_calibration(path)
    assert message in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)


def test_the_command_prints_every_solver_and_writes_calib_json(tmp_path, capsys):
    out = tmp_path / "calib.json"
    assert main(["calibrate", "--poses", "5", *SMALL, "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert all(name in printed for name in calibration.SOLVERS) and "error mm" in printed
    assert load_calibration(out).shape == (4, 4)
    record = json.loads(out.read_text())
    assert record["settings"]["camera"]["width"] == 320 and len(record["views"]) == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calib.json"]  # no temporary left


def test_an_interrupted_command_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, capsys):
    out = tmp_path / "calib.json"
    out.write_text("old")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr("graspdata.atomic.os.replace", interrupted)
    assert main(["calibrate", "--poses", "3", *SMALL, "-o", str(out)]) == 130
    assert out.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["calib.json"]
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize(("flag", "value"), [("--poses", "2"), ("--noise", "-1"), ("--noise", "nan")])
def test_nonsense_settings_are_refused_in_one_line(tmp_path, capsys, flag, value):
    assert main(["calibrate", flag, value, "-o", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert flag in err and err.count("\n") == 1 and not (tmp_path / "c.json").exists()


def test_an_unwritable_output_is_one_line(tmp_path, capsys):
    assert main(["calibrate", "--poses", "3", *SMALL, "-o", str(tmp_path / "missing" / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "cannot write the calibration" in err and err.count("\n") == 1
