"""graspdata expand end to end: counts, ids, extras, attrs, drops, cropping, cameras, splits, CLI errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from graspdata.cli import main
from graspdata.errors import GraspDataError
from graspdata.expand import scene
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.expand.transform import rotation
from graspdata.format import GraspFile
from graspdata.render import apply
from graspdata.validate import validate_file


def run(src, out, **kwargs):
    return expand(src, out, ExpandOptions(progress=False, **kwargs))


def test_scene_writes_every_rotation_with_its_extras_and_attrs(mixed_file, tmp_path):
    out = tmp_path / "s.h5"
    report = run(mixed_file, out, scheme="scene-5deg")
    assert report.samples == 3 * 72
    assert validate_file(out) == []
    with GraspFile(out) as f:
        assert f.ids[:2] == ["bar/000/r000", "bar/000/r005"] and f.ids[-1] == "bar/002/r355"
        assert np.array_equal(f.h5["samples/rotation"][:72], np.arange(0, 360, 5, dtype=np.float32))
        assert np.array_equal(f.h5["samples/source_index"][:], np.repeat(np.arange(3), 72))
        assert f.h5["samples/object_id"][72].decode() == "obj1"
        expansion = json.loads(f.attrs["expansion"])
        assert (
            expansion["scheme"] == "scene-5deg" and expansion["step"] == 5.0 and expansion["rotations"] == 72
        )
        assert f.attrs["depth_kind"] == "camera_z" and f.attrs["sources"][0]["kind"] == "test"
        assert "(source) a source warning" in f.log()
        assert f.splits()["image-wise"]["test"].tolist() == list(range(72, 144))
        assert f.h5["splits/image-wise"].attrs["seed"] == 7


def test_scene_nan_outside_the_source_but_depth_filled_is_complete(mixed_file, tmp_path):
    out = tmp_path / "s.h5"
    run(mixed_file, out, scheme="scene-5deg", step=45.0)
    with GraspFile(out) as f:
        s = f.sample(1)  # 45 degrees: the corners come from outside the source
    assert np.isnan(s.depth[0, 0]) and s.rgb[0, 0].sum() == 0 and s.instance_mask[0, 0] == 0
    assert np.isfinite(s.depth_filled).all()
    assert set(np.unique(s.depth[np.isfinite(s.depth)])) <= {np.float32(0.65), np.float32(0.7)}


def test_scene_drops_and_logs_grasps_that_leave_the_frame(bar_file, tmp_path):
    corner = np.array([[150.0, 12.0, 0.0, 12.0, 4.0]])  # near the top-right corner: leaves when rotated
    out = tmp_path / "s.h5"
    report = run(bar_file(extra_grasps=corner), out, scheme="scene-5deg", step=90.0)
    with GraspFile(out) as f:
        counts = np.diff(f.h5["grasps/offsets"][:]).tolist()
        assert counts == [2, 1, 2, 1]
        assert f.log() == [
            "bar/000: dropped 2 grasps that left the frame, in 2 of 4 rotations",
            "(source) a source warning",
        ]
    assert report.warnings == ["bar/000: dropped 2 grasps that left the frame, in 2 of 4 rotations"]


def test_center_crop_centres_the_object_then_size_resamples(bar_file, tmp_path):
    src = bar_file(centre=(40.0, 30.0), theta_deg=0.0)
    out = tmp_path / "s.h5"
    run(src, out, scheme="scene-5deg", step=90.0, center_crop=80, size=(40, 40))
    with GraspFile(out) as f:
        assert f.image_size == (40, 40)
        for i in range(4):
            s = f.sample(i)
            rows, cols = np.nonzero(s.instance_mask)
            assert (
                abs((cols.min() + cols.max()) / 2 - 19.5) <= 1
                and abs((rows.min() + rows.max()) / 2 - 19.5) <= 1
            )
            assert np.allclose(s.grasps.params[0, :2], 19.5, atol=0.6)
            assert np.isclose(s.grasps.params[0, 3], 30.0, atol=1e-3)  # 60 px opening, halved
    assert validate_file(out) == []


def test_scene_camera_follows_the_rotation(bar_file, tmp_path):
    src = bar_file()
    out = tmp_path / "s.h5"
    run(src, out, scheme="scene-5deg", step=30.0)
    with GraspFile(src) as f:
        k0, pose0 = f.sample(0).camera_K.astype(np.float64), f.sample(0).camera_pose.astype(np.float64)
    world = pose0 @ np.array([0.05, -0.03, 0.8, 1.0])
    with GraspFile(out) as f:
        for i in (0, 4):
            s = f.sample(i)
            cam = np.linalg.inv(s.camera_pose.astype(np.float64)) @ world
            pixel = (s.camera_K.astype(np.float64) @ cam[:3])[:2] / cam[2]
            cam0 = np.linalg.inv(pose0) @ world
            pixel0 = (k0 @ cam0[:3])[:2] / cam0[2]
            m = rotation(float(s.extra["rotation"]), (79.5, 59.5))
            assert np.allclose(pixel, apply(m, pixel0), atol=1e-2)


def test_ynet_counts_extras_and_positive_only(mixed_file, tmp_path):
    out, pos = tmp_path / "y.h5", tmp_path / "p.h5"
    assert run(mixed_file, out, scheme="ynet-1deg", step=10.0).samples == 9 * 18
    assert run(mixed_file, pos, scheme="ynet-1deg", step=10.0, positive_only=True).samples == 6 * 18
    with GraspFile(out) as f, GraspFile(pos) as p:
        assert f.image_size == (112, 112) and np.all(np.diff(f.h5["grasps/offsets"][:]) == 1)
        assert f.ids[18] == "bar/000/g001/r000"
        assert f.h5["samples/source_grasp"][:].tolist() == np.repeat(np.tile([0, 1, 2], 3), 18).tolist()
        assert not f.h5["grasps/positive"][18:36].any()
        assert p.h5["grasps/positive"][:].all()
        assert sorted(set(p.h5["samples/source_grasp"][:].tolist())) == [0, 2]
    assert validate_file(out) == [] and validate_file(pos) == []


def test_ynet_crop_holds_the_whole_rectangle_at_every_rotation(mixed_file, tmp_path):
    out = tmp_path / "y.h5"
    run(mixed_file, out, scheme="ynet-1deg", step=3.0, crop_size=64)
    with GraspFile(out) as f:
        corners = f.h5["grasps/corners"][:]
        params = f.h5["grasps/params"][:]
    assert corners.min() >= -0.5 - 1e-3 and corners.max() <= 63.5 + 1e-3
    assert np.allclose(params[:, :2], 31.5, atol=1e-3)
    assert np.allclose(np.hypot(params[:, 3], params[:, 4]), 64.0, atol=1e-2)  # diagonal = crop side


def test_streaming_writes_in_bounded_batches(mixed_file, tmp_path, monkeypatch):
    from graspdata.expand import run as run_module
    from graspdata.format import GraspWriter

    monkeypatch.setattr(run_module, "BATCH_SAMPLES", 16)
    batches, produced = [], []
    original = GraspWriter.extend
    materialise = run_module.materialise

    def spy_extend(self, samples):
        batches.append((len(samples), len(produced)))
        original(self, samples)

    def spy_materialise(*args):
        produced.append(1)
        return materialise(*args)

    monkeypatch.setattr(GraspWriter, "extend", spy_extend)
    monkeypatch.setattr(run_module, "materialise", spy_materialise)
    run(mixed_file, tmp_path / "y.h5", scheme="ynet-1deg", step=4.0)
    total = 9 * 45
    assert sum(n for n, _ in batches) == total
    assert max(n for n, _ in batches) <= 16
    # each batch is written as soon as it is full: never more than one batch is waiting
    assert all(made - sum(n for n, _ in batches[:k]) <= 16 for k, (_, made) in enumerate(batches))


def test_memory_does_not_grow_with_the_number_of_crops(bar_file, tmp_path, monkeypatch):
    import tracemalloc

    from graspdata.expand import run as run_module

    monkeypatch.setattr(run_module, "BATCH_BYTES", 2 << 20)
    peaks = []
    for n in (1, 6):
        src = bar_file(n=n, name=f"src{n}.h5")
        tracemalloc.start()
        run(src, tmp_path / f"y{n}.h5", scheme="ynet-1deg", step=2.0)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 1.3 * peaks[0], peaks  # 6x the crops, about the same peak


def test_interrupted_expansion_leaves_nothing(mixed_file, tmp_path, monkeypatch):
    calls = []

    def boom(*args):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(*args)

    original = scene.base_of
    monkeypatch.setattr(scene, "base_of", boom)
    with pytest.raises(KeyboardInterrupt):
        run(mixed_file, tmp_path / "out.h5", scheme="scene-5deg")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mixed.h5"]


@pytest.mark.parametrize(
    "args,message",
    [
        (
            ["--scheme", "ynet-1deg", "--center-crop", "50"],
            "--center-crop applies to --scheme scene-5deg only",
        ),
        (["--scheme", "scene-5deg", "--positive-only"], "--positive-only applies to --scheme ynet-1deg only"),
        (["--scheme", "scene-5deg", "--step", "0"], "--step must be in (0, 360] degrees"),
        (["--scheme", "ynet-1deg", "--crop-size", "0"], "--crop-size must be at least 1 pixel"),
    ],
)
def test_cli_rejects_bad_options_in_one_line(mixed_file, tmp_path, capsys, args, message):
    assert main(["expand", str(mixed_file), "-o", str(tmp_path / "o.h5"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"graspdata: error: {message}"
    assert not (tmp_path / "o.h5").exists()


def test_cli_missing_input_and_overwrite(mixed_file, tmp_path, capsys):
    assert (
        main(["expand", str(tmp_path / "no.h5"), "--scheme", "scene-5deg", "-o", str(tmp_path / "o.h5")]) == 2
    )
    assert "no such file" in capsys.readouterr().err
    assert main(["expand", str(mixed_file), "--scheme", "scene-5deg", "-o", str(mixed_file)]) == 2
    assert "overwrite the input" in capsys.readouterr().err


def test_cli_writes_a_valid_lazy_file(mixed_file, tmp_path, capsys):
    out = tmp_path / "o.h5"
    argv = ["expand", str(mixed_file), "--scheme", "ynet-1deg", "--lazy", "--step", "30", "-o", str(out)]
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out}: 54 samples, 54 grasps")
    assert main(["validate", str(out)]) == 0


def test_empty_source_is_an_error(tmp_path):
    from graspdata.format import GraspWriter

    empty = tmp_path / "empty.h5"
    with GraspWriter(empty, (10, 10), depth_kind="camera_z"):
        pass
    with pytest.raises(GraspDataError, match="no samples"):
        run(empty, tmp_path / "o.h5", scheme="scene-5deg")
