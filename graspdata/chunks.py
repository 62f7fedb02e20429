"""Chunks written and read around HDF5's own filter pipeline: rows compressed in threads, chunks inflated here.

HDF5 compresses inside h5py's lock, one chunk after another, with zlib. Here each chunk goes through the
same filters as HDF5's own (byte shuffle, then deflate) but deflated by ISA-L (python-isal: the same zlib
stream format, 4-10x faster at level 1), optionally in a thread pool (both release the GIL), and is stored with
`write_direct_chunk`, so plain h5py reads the file exactly as if HDF5 had written it. Readers inflate chunks
the same way (`read_direct_chunk`, then ISA-L), about twice as fast as HDF5's own read.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor

import h5py
import numpy as np
from h5py import h5z
from isal import isal_zlib

_DIRECT = ((h5z.FILTER_SHUFFLE, h5z.FILTER_DEFLATE), (h5z.FILTER_DEFLATE,))


def write_rows(
    ds: h5py.Dataset, start: int, rows: Sequence[np.ndarray], pool: Executor | None = None
) -> None:
    """Store rows[k] at ds[start + k] (the dataset must already be large enough)."""
    if not direct_writable(ds):
        ds[start : start + len(rows)] = _stack(ds, rows)
        return
    level, shuffle, dtype = int(ds.compression_opts), bool(ds.shuffle), ds.dtype
    zero = (0,) * (ds.ndim - 1)
    mapper = pool.map if pool is not None else map
    for k, chunk in enumerate(mapper(lambda row: encode_chunk(row, dtype, shuffle, level), rows)):
        ds.id.write_direct_chunk((start + k, *zero), chunk)


def encode_chunk(row: np.ndarray, dtype: np.dtype, shuffle: bool, level: int) -> bytes:
    """One chunk as HDF5's (shuffle +) deflate filters would store it."""
    raw = np.ascontiguousarray(row, dtype)
    if shuffle:
        raw = raw.view(np.uint8).reshape(-1, np.dtype(dtype).itemsize).T
    return isal_zlib.compress(raw.tobytes(), min(level, isal_zlib.ISAL_BEST_COMPRESSION))


def direct_writable(ds: h5py.Dataset) -> bool:
    """Numeric, one row per chunk, and filtered by (shuffle +) deflate only."""
    return ds.chunks == (1, *ds.shape[1:]) and deflated(ds)


def deflated(ds: h5py.Dataset) -> bool:
    """Numeric, chunked and filtered by (shuffle +) deflate only: its chunks can be inflated here."""
    if ds.chunks is None or ds.dtype.kind not in "biuf":
        return False
    plist = ds.id.get_create_plist()
    codes = tuple(plist.get_filter(k)[0] for k in range(plist.get_nfilters()))
    return codes in _DIRECT and ds.compression_opts is not None


def decode_chunk(ds: h5py.Dataset, offsets: tuple[int, ...]) -> np.ndarray | None:
    """The chunk of a `deflated` dataset that starts at `offsets`, as an owned array of the chunk's shape.

    None where the chunk is not stored or was stored with a filter skipped (read it through h5py).
    """
    try:
        mask, chunk = ds.id.read_direct_chunk(offsets)
    except (OSError, KeyError, ValueError):
        return None
    if mask:
        return None
    dtype = ds.dtype
    raw = np.frombuffer(isal_zlib.decompress(chunk), np.uint8)  # immutable bytes: own them, once
    shuffled = ds.shuffle and dtype.itemsize > 1
    owned = raw.reshape(dtype.itemsize, -1).T.copy() if shuffled else raw.copy()
    return owned.view(dtype).reshape(ds.chunks)


def _stack(ds: h5py.Dataset, rows: Sequence[np.ndarray]) -> np.ndarray:
    if h5py.check_string_dtype(ds.dtype) is not None:
        return np.array([str(r) for r in rows], dtype=object)
    return np.stack([np.asarray(r) for r in rows]).astype(ds.dtype, copy=False)


class RowReader:
    """Reads ds[i] of a one-row-per-chunk dataset by inflating its chunk with ISA-L (about 2x h5py's read).

    Falls back to plain h5py for other layouts, unwritten chunks and chunks stored with a filter skipped.
    Always returns an owned, writable array (or a str).
    """

    def __init__(self, ds: h5py.Dataset):
        self.ds = ds
        self.direct = direct_writable(ds)
        self.zero = (0,) * (ds.ndim - 1)

    def __call__(self, i: int) -> np.ndarray:
        value = decode_chunk(self.ds, (i, *self.zero)) if self.direct else None
        if value is None:
            return self.ds[i]
        return value.reshape(self.ds.shape[1:])
