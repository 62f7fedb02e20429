import numpy as np
import pytest
import tifffile

from graspdata import export
from graspdata.cli import main
from graspdata.convert import cornell
from graspdata.convert.engine import ConvertOptions
from graspdata.format import GraspFile, GraspWriter
from graspdata.geometry import angle_diff
from graspdata.validate import validate_file
from tests.factories import make_file, make_sample
from tests.fake_cornell import write_dataset

SIZE = (480, 640)


def convert(src, out, **kw):
    return cornell.convert(src, out, ConvertOptions(workers=1, progress=False), **kw)


def unified(path, n=3):
    """A 480x640 file whose grasps come from arbitrary float parameters (not from Cornell text)."""
    with GraspWriter(path, SIZE, depth_kind="range", sources=[{"kind": "test", "root": "mem"}]) as w:
        for i in range(n):
            w.append(make_sample(i, SIZE, n_pos=4, n_neg=3).complete())
    return path


def test_round_trip_of_any_file_keeps_the_grasps(tmp_path):
    src = unified(tmp_path / "in.h5")
    assert main(["export", str(src), "--to", "cornell", str(tmp_path / "out"), "--quiet"]) == 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names[:4] == ["pcd0100cneg.txt", "pcd0100cpos.txt", "pcd0100d.tiff", "pcd0100r.png"]
    assert names[-1] == "z.txt" and len(names) == 13
    back = convert(tmp_path / "out", tmp_path / "back.h5", z_txt=tmp_path / "out/z.txt")
    assert back.warnings == [] and validate_file(back.path) == []
    with GraspFile(src) as a, GraspFile(back.path) as b:
        assert b.ids == ["cornell/pcd0100", "cornell/pcd0101", "cornell/pcd0102"]
        for i in range(len(a)):
            ga, gb = a.grasps(i), b.grasps(i)
            assert np.array_equal(ga.corners, gb.corners)
            assert np.array_equal(ga.positive, gb.positive)
            assert np.allclose(ga.params[:, [0, 1, 3, 4]], gb.params[:, [0, 1, 3, 4]], atol=1e-4)
            assert (angle_diff(ga.params[:, 2], gb.params[:, 2]) < 1e-5).all()
            sa, sb = a.sample(i), b.sample(i)
            assert np.array_equal(sa.rgb, sb.rgb)
            assert np.array_equal(sa.depth_filled, sb.depth)
            assert sa.object_id == sb.object_id


def test_cornell_ids_keep_their_numbers_and_grasps_come_back_exactly(tmp_path):
    first = convert(write_dataset(tmp_path / "cornell", (100, 205)), tmp_path / "a.h5")
    export.export_cornell(first.path, tmp_path / "out", progress=False)
    assert (tmp_path / "out/pcd0205cpos.txt").read_text().splitlines()[:2] == ["253 319.7", "309 324"]
    again = convert(tmp_path / "out", tmp_path / "b.h5")
    with GraspFile(first.path) as a, GraspFile(again.path) as b:
        assert a.ids == b.ids == ["cornell/pcd0100", "cornell/pcd0205"]
        for i in range(2):
            for name in ("params", "corners", "positive", "score"):
                assert np.array_equal(getattr(a.grasps(i), name), getattr(b.grasps(i), name))


def test_numbers_for_other_and_repeated_ids():
    ids = ["cornell/pcd0100", "jacquard/0_ab", "cornell/pcd0100", "cornell/pcd0102", "sim/7"]
    assert export.cornell_numbers(ids) == [100, 101, 103, 102, 104]


def test_shortest_float_text_reads_back_exactly():
    values = np.float32([0.1, 1 / 3, 319.7, -2.5e-3, 1234.5678])
    text = export.corner_text(np.stack([values, values[::-1]], axis=1))
    assert np.array_equal(np.float32(np.loadtxt(text.splitlines())), np.stack([values, values[::-1]], 1))


def test_raw_depth_keeps_the_holes(tmp_path):
    src = unified(tmp_path / "in.h5", n=1)
    export.export_cornell(src, tmp_path / "out", raw_depth=True, progress=False)
    depth = tifffile.imread(tmp_path / "out/pcd0100d.tiff")
    with GraspFile(src) as f:
        assert np.array_equal(depth, f.sample(0).depth, equal_nan=True)
    assert np.isnan(depth).any()


def test_existing_folder_is_refused_unless_overwrite(tmp_path, capsys):
    src = unified(tmp_path / "in.h5", n=1)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["export", str(src), "--to", "cornell", str(out), "--quiet"]) == 2
    assert "not empty (use --overwrite" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert main(["export", str(src), "--to", "cornell", str(out), "--quiet", "--overwrite"]) == 0
    assert not (out / "keep.txt").exists() and (out / "pcd0100r.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.h5", "out"]


def test_interrupted_export_leaves_nothing(tmp_path, monkeypatch):
    src = unified(tmp_path / "in.h5")
    write = export._write_sample
    calls = []

    def interrupted(*args):
        calls.append(args)
        if len(calls) == 2:
            raise KeyboardInterrupt
        write(*args)

    monkeypatch.setattr(export, "_write_sample", interrupted)
    with pytest.raises(KeyboardInterrupt):
        export.export_cornell(src, tmp_path / "out", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.h5"]


def test_warns_when_the_file_is_not_cornell_like(tmp_path, capsys):
    src = make_file(tmp_path / "small.h5", n=2)
    assert main(["export", str(src), "--to", "cornell", str(tmp_path / "out"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "images are 96x128; Cornell tools expect 480x640" in err
    assert "depth is camera_z; Cornell tiffs are read as range" in err
