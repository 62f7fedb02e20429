import pickle

import h5py
import numpy as np
import pytest

from graspdata.errors import FormatError
from graspdata.format import GraspFile, GraspWriter, temporary_path
from tests.factories import make_file, make_sample


def test_round_trip(tmp_path):
    path = make_file(tmp_path / "a.h5", n=4)
    with GraspFile(path) as f:
        assert len(f) == 4
        s = f.sample(2)
        want = make_sample(2).complete()
        assert s.id == "test/0002" and s.object_id == "obj2"
        assert np.array_equal(s.rgb, want.rgb)
        assert np.array_equal(s.depth, want.depth, equal_nan=True)
        assert np.array_equal(s.quality, want.quality)
        assert np.array_equal(s.grasps.params, want.grasps.params)
        assert s.grasps.positive.tolist() == [True] * 3 + [False] * 2
        assert f.attrs["format_version"] == 1 and f.attrs["image_size"] == [96, 128]
        assert f.index_of("test/0003") == 3


def test_one_chunk_per_sample_and_float_filter(tmp_path):
    path = make_file(tmp_path / "a.h5", n=2)
    with h5py.File(path) as h5:
        assert h5["samples/rgb"].chunks == (1, 96, 128, 3)
        assert h5["samples/depth"].shuffle and h5["samples/depth"].compression == "gzip"
        assert h5["grasps/offsets"][:].tolist() == [0, 5, 10]
        label_bytes = h5["samples/quality"].id.get_storage_size()
        assert label_bytes < 0.1 * 2 * 96 * 128


def test_reader_pickles_without_handle_and_reopens(tmp_path):
    path = make_file(tmp_path / "a.h5", n=2)
    f = GraspFile(path)
    f.read(0)
    clone = pickle.loads(pickle.dumps(f))
    assert clone._h5 is None
    assert np.array_equal(clone.read(1)["rgb"], f.read(1)["rgb"])


def test_reader_works_in_dataloader_workers(tmp_path):
    torch = pytest.importorskip("torch")
    path = make_file(tmp_path / "a.h5", n=4)

    class Dataset(torch.utils.data.Dataset):
        def __init__(self):
            self.f = GraspFile(path)

        def __len__(self):
            return len(self.f)

        def __getitem__(self, i):
            return torch.from_numpy(self.f.read(i, ("quality",))["quality"]).sum()

    loader = torch.utils.data.DataLoader(Dataset(), batch_size=2, num_workers=2)
    sums = torch.cat(list(loader)).tolist()
    with GraspFile(path) as f:
        assert sums == [int(f.read(i, ("quality",))["quality"].sum()) for i in range(4)]


def test_unknown_major_version_is_refused(tmp_path):
    path = make_file(tmp_path / "a.h5", n=1)
    with h5py.File(path, "a") as h5:
        h5.attrs["format_version"] = 2
    with pytest.raises(FormatError, match="format version 2 is not supported"):
        GraspFile(path)


def test_not_a_grasp_file(tmp_path):
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as h5:
        h5["x"] = 1
    with pytest.raises(FormatError, match="not a unified grasp file"):
        GraspFile(plain)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5")
    with pytest.raises(FormatError, match="not an HDF5 file"):
        GraspFile(junk)


def test_failed_write_leaves_nothing(tmp_path):
    out = tmp_path / "out.h5"
    with pytest.raises(RuntimeError), GraspWriter(out, (96, 128), depth_kind="range") as w:
        w.append(make_sample(0).complete())
        assert temporary_path(out).exists() and not out.exists()
        raise RuntimeError("boom")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_extra_fields_and_splits(tmp_path):
    out = tmp_path / "x.h5"
    with GraspWriter(out, (96, 128), depth_kind="range") as w:
        for i in range(3):
            s = make_sample(i).complete()
            s.extra["rotation"] = np.float32(5 * i)
            w.append(s)
        w.add_split("image", {"train": [0, 1], "test": [2]}, {"seed": 0})
    with GraspFile(out) as f:
        assert f.sample(2).extra["rotation"] == 10
        assert f.splits()["image"]["train"].tolist() == [0, 1]


def test_theta_just_below_pi_is_stored_in_range():
    from graspdata.sample import Grasps

    g = Grasps.from_params([[10, 10, np.pi - 1e-9, 20, 5]], [True])
    assert 0 <= g.params[0, 2] < np.float32(np.pi)


def test_auto_compression_leaves_incompressible_images_raw(tmp_path):
    from tests.factories import make_sample

    noisy = make_sample(0)
    noisy.rgb = np.random.default_rng(0).integers(0, 256, noisy.rgb.shape, dtype=np.uint8)
    out = tmp_path / "auto.h5"
    with GraspWriter(out, (96, 128), depth_kind="range") as w:
        w.append(noisy.complete())
        w.append(make_sample(1).complete())
    with h5py.File(out) as h5:
        assert h5["samples/rgb"].compression is None
        assert h5["samples/depth"].compression == "gzip" and h5["samples/depth_filled"].compression == "gzip"
        assert h5["samples/quality"].compression == "gzip"
    from graspdata.validate import validate_file

    assert validate_file(out) == []
    with GraspFile(out) as f:
        assert np.array_equal(f.read(0)["rgb"], noisy.rgb)
