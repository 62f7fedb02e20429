"""Batched writes: threaded direct-chunk gzip reads back exactly, and extend() writes what append() writes."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest

from graspdata.chunks import direct_writable, write_rows
from graspdata.format import GraspWriter


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float16, np.float32])
@pytest.mark.parametrize("shuffle", [True, False])
def test_direct_chunks_read_back_exactly(tmp_path, dtype, shuffle):
    rng = np.random.default_rng(1)
    rows = (rng.random((5, 7, 9)) * 200).astype(dtype)
    with h5py.File(tmp_path / "x.h5", "w") as h5:
        ds = h5.create_dataset(
            "a", (5, 7, 9), dtype, chunks=(1, 7, 9), compression="gzip", compression_opts=1, shuffle=shuffle
        )
        assert direct_writable(ds)
        with ThreadPoolExecutor(2) as pool:
            write_rows(ds, 0, list(rows), pool)
    with h5py.File(tmp_path / "x.h5", "r") as h5:
        assert np.array_equal(h5["a"][:], rows)


def test_lzf_and_strings_fall_back_to_plain_writes(tmp_path):
    with h5py.File(tmp_path / "x.h5", "w") as h5:
        lzf = h5.create_dataset("a", (2, 4), np.float32, chunks=(1, 4), compression="lzf")
        names = h5.create_dataset("s", (2,), h5py.string_dtype(), chunks=(2,))
        assert not direct_writable(lzf) and not direct_writable(names)
        with ThreadPoolExecutor(2) as pool:
            write_rows(lzf, 0, [np.ones(4), np.zeros(4)], pool)
            write_rows(names, 0, ["a", "b"], pool)
        assert lzf[:].tolist() == [[1] * 4, [0] * 4] and names.asstr()[:].tolist() == ["a", "b"]


@pytest.mark.parametrize("compression", ["gzip", "lzf"])
def test_extend_writes_exactly_what_append_writes(tmp_path, compression, bar_sample):
    samples = [bar_sample(i, 10.0 * i, extra_grasps=np.array([[50.0, 40, 1, 20, 5]] * i)) for i in range(4)]
    for s in samples:
        s.complete()
        s.extra = {"rotation": np.float32(s.grasps.params[0, 2]), "tag": np.arange(3) + len(s.grasps)}
    paths = [tmp_path / "append.h5", tmp_path / "extend.h5"]
    for path in paths:
        with GraspWriter(path, samples[0].size, depth_kind="camera_z", compression=compression) as w:
            if path.stem == "append":
                for s in samples:
                    w.append(s)
            else:
                w.extend(samples[:1])
                w.extend(samples[1:])
    with h5py.File(paths[0], "r") as a, h5py.File(paths[1], "r") as b:
        for group in ("samples", "grasps"):
            assert set(a[group]) == set(b[group])
            for name in a[group]:
                x, y = a[group][name][:], b[group][name][:]
                same = x.tolist() == y.tolist() if x.dtype.kind == "O" else x.tobytes() == y.tobytes()
                assert x.dtype == y.dtype and same, name
        assert b["grasps/offsets"][:].tolist() == [0, 1, 3, 6, 10]
