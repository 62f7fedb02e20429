import errno
import multiprocessing
import os
import pickle
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from graspdata.errors import FormatError, GraspDataError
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
    assert clone._local is None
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


@pytest.mark.parametrize("compression", ["gzip", "lzf", "none", "auto"])
def test_read_returns_owned_writable_arrays(tmp_path, compression):
    torch = pytest.importorskip("torch")
    path = make_file(tmp_path / "a.h5", n=2, compression=compression)
    with GraspFile(path) as f:
        fields = ("rgb", "depth", "depth_filled", "instance_mask", "quality", "angle", "width", "camera_K")
        for name, value in f.read(1, fields).items():
            assert value.flags.writeable, name
            base = value
            while base.base is not None:
                base = base.base
            assert isinstance(base, np.ndarray) and base.flags.owndata, name  # not a view of immutable bytes
            value[...] = 0  # in-place augmentation
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                torch.from_numpy(value)
        assert f.read(1, ("rgb",))["rgb"].any()  # what a caller changed is not what the next read gets


@pytest.mark.parametrize("i", [2, -1])
def test_reading_past_the_samples_is_refused_in_one_line(tmp_path, i):
    with (
        GraspFile(make_file(tmp_path / "a.h5", n=2)) as f,
        pytest.raises(GraspDataError, match="out of range"),
    ):
        f.read(i, ("rgb",))


def test_constructor_checks_the_header_and_closes_the_file(tmp_path):
    path = make_file(tmp_path / "a.h5", n=2)
    before = h5py.h5f.get_obj_count(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE)
    f = GraspFile(path)
    assert h5py.h5f.get_obj_count(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE) == before
    assert len(f) == 2 and f.image_size == (96, 128)  # from the header, still closed
    assert h5py.h5f.get_obj_count(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE) == before
    f.read(0)
    assert h5py.h5f.get_obj_count(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE) == before + 1
    f.close()
    assert h5py.h5f.get_obj_count(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE) == before


def test_a_forked_child_opens_its_own_handle(tmp_path):
    path = make_file(tmp_path / "a.h5", n=3)
    f = GraspFile(path)
    want = f.read(2, ("rgb", "quality"))  # the parent has its handle open
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_read_in_child, args=(f, queue))  # forked: f is inherited, not pickled
    child.start()
    got = queue.get(timeout=60)
    child.join(60)
    assert got.pop("inherited_pid") == os.getpid() and got.pop("reopened")
    assert all(np.array_equal(got[name], want[name]) for name in want)
    f.close()


def _read_in_child(f: GraspFile, queue) -> None:
    inherited = f._local
    out = f.read(2, ("rgb", "quality"))
    out["inherited_pid"] = inherited.pid
    out["reopened"] = f._local is not inherited and f._local.pid == os.getpid()
    queue.put(out)


def _count_reads(monkeypatch) -> list[str]:
    """Every dataset read from now on (through h5py or by inflating a chunk here), by dataset name."""
    import graspdata.rowcache

    reads: list[str] = []
    original, decode = h5py.Dataset.__getitem__, graspdata.rowcache.decode_chunk

    def counting(self, key):
        reads.append(self.name)
        return original(self, key)

    def counting_decode(ds, offsets):
        reads.append(ds.name)
        return decode(ds, offsets)

    monkeypatch.setattr(h5py.Dataset, "__getitem__", counting)
    monkeypatch.setattr(graspdata.rowcache, "decode_chunk", counting_decode)
    return reads


def test_ids_and_index_of_read_the_ids_once(tmp_path, monkeypatch):
    path = make_file(tmp_path / "a.h5", n=6)
    with GraspFile(path) as f:
        reads = _count_reads(monkeypatch)
        assert [f.index_of(f"test/{i:04d}") for i in range(6)] == list(range(6))
        assert f.ids == [f"test/{i:04d}" for i in range(6)]
        f.ids.append("x")  # a caller's list is its own
        assert len(f.ids) == 6
        assert reads.count("/samples/id") == 1
        with pytest.raises(GraspDataError, match="no sample with id 'nope'"):
            f.index_of("nope")


def test_grasps_read_each_table_block_once(tmp_path, monkeypatch):
    path = make_file(tmp_path / "a.h5", n=6)
    with GraspFile(path) as f:
        reads = _count_reads(monkeypatch)
        got = [f.grasps(i) for i in range(6)] * 2
        assert len(reads) == 6  # offsets + five columns, one block each, for 12 calls
    want = make_sample(4).complete().grasps
    assert np.array_equal(got[4].params, want.params) and got[4].positive.tolist() == want.positive.tolist()
    assert np.array_equal(got[4].corners, want.corners) and np.array_equal(got[4].score, want.score)
    got[4].params[:] = 0  # a copy: the cache keeps its rows
    with GraspFile(path) as f:
        assert np.array_equal(f.grasps(4).params, want.params)


def test_row_cache_reads_across_blocks_and_stays_within_its_budget(tmp_path):
    from graspdata.rowcache import RowCache

    path = tmp_path / "t.h5"
    values = np.arange(10_000 * 5, dtype=np.float32).reshape(-1, 5)
    with h5py.File(path, "w") as h5:
        h5.create_dataset("t", data=values, chunks=(1000, 5))
    with h5py.File(path) as h5:
        cache = RowCache(h5, budget=3 * 1000 * 5 * 4)
        for lo, hi in ((0, 3), (999, 1001), (2500, 6100), (9999, 10_000), (42, 42)):
            assert np.array_equal(cache.rows("t", lo, hi), values[lo:hi])
        assert cache._bytes <= cache.budget


def test_image_cache_bound_comes_from_the_environment(tmp_path, monkeypatch):
    from graspdata.imagecache import CACHE_ENV, IMAGE_CACHE_BYTES, ImageCache

    path = make_file(tmp_path / "t.h5", n=3)
    with h5py.File(path) as h5:
        monkeypatch.delenv(CACHE_ENV, raising=False)
        assert ImageCache(h5).budget == IMAGE_CACHE_BYTES
        monkeypatch.setenv(CACHE_ENV, "0")
        cache = ImageCache(h5)
        window = (slice(10, 40), slice(20, 60))
        first = cache.window("samples/depth_filled", 1, *window).copy()
        assert cache.budget == 0 and np.array_equal(cache.window("samples/depth_filled", 1, *window), first)
        assert np.array_equal(first, h5["samples/depth_filled"][1][window])
        for bad in ("lots", "-5"):
            monkeypatch.setenv(CACHE_ENV, bad)
            with pytest.raises(GraspDataError, match=CACHE_ENV):
                ImageCache(h5)


def test_a_bad_image_cache_bound_stops_a_command_in_one_line(tmp_path, monkeypatch, capsys):
    from graspdata.cli import main as graspdata_main

    monkeypatch.setenv("GRASPKIT_IMAGE_CACHE_MB", "lots")
    assert graspdata_main(["info", str(make_file(tmp_path / "t.h5", n=1))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "GRASPKIT_IMAGE_CACHE_MB" in err


def test_close_failure_removes_the_temporary_file(tmp_path, monkeypatch):
    out = tmp_path / "out.h5"
    w = GraspWriter(out, (96, 128), depth_kind="range")
    w.append(make_sample(0).complete())

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(w.h5, "create_dataset", full_disk)  # writing /log fails
    with pytest.raises(GraspDataError, match="No space left on device"):
        w.close()
    assert list(tmp_path.iterdir()) == []


def test_failing_hdf5_close_removes_the_temporary_file(tmp_path, monkeypatch):
    out = tmp_path / "out.h5"
    w = GraspWriter(out, (96, 128), depth_kind="range")
    w.append(make_sample(0).complete())
    real_close = w.h5.close

    def failing_close():
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(w.h5, "close", failing_close)
    with pytest.raises(GraspDataError, match=r"out\.h5.*No space left|No space left.*out\.h5"):
        w.close()
    real_close()
    assert list(tmp_path.iterdir()) == []


def test_close_flushes_to_disk_before_the_rename(tmp_path, monkeypatch):
    import graspdata.format as format_module

    events: list[tuple[str, str]] = []
    monkeypatch.setattr(format_module, "fsync", lambda p: events.append(("fsync", Path(p).name)))
    real_replace = os.replace
    monkeypatch.setattr(
        format_module.os,
        "replace",
        lambda a, b: (events.append(("replace", Path(b).name)), real_replace(a, b)),
    )
    out = tmp_path / "out.h5"
    with GraspWriter(out, (96, 128), depth_kind="range") as w:
        w.append(make_sample(0).complete())
    assert events[:2] == [("fsync", temporary_path(out).name), ("replace", "out.h5")]
    assert out.exists()


def test_format_facts_live_in_the_format_layer(tmp_path):
    from graspdata.format import CORE_ATTRS, mask_method

    path = make_file(tmp_path / "a.h5", n=1, instance_mask_method="background-subtraction")
    with GraspFile(path) as f:
        assert mask_method(f) == "background-subtraction"
        assert set(f.attrs) == set(CORE_ATTRS)
