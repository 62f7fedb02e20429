"""Rows of a file's small tables (/grasps, per-sample indices), cached per process in bounded memory.

A read takes whole blocks (one HDF5 chunk, e.g. 4,096 rows of /grasps/params) into a least-recently-used
map bounded by their bytes, and slices them: a table up to ROW_CACHE_BYTES ends up wholly in memory after its
blocks were read once; a larger one keeps its recently used blocks. A row read then costs a numpy slice
instead of an HDF5 call (and h5py's slow conversion of bool columns). Not shared between threads.
"""

from __future__ import annotations

from collections import OrderedDict

import h5py
import numpy as np

from graspdata.chunks import decode_chunk, deflated

ROW_CACHE_BYTES = 32 << 20  # decoded blocks kept per file and process
_BLOCK = 4096  # rows per block of an unchunked dataset


class RowCache:
    """h5[name][lo:hi] of datasets chunked along their first axis, through an LRU of decoded blocks."""

    def __init__(self, h5: h5py.File, budget: int = ROW_CACHE_BYTES):
        self.h5 = h5
        self.budget = budget
        self._tables: dict[str, tuple[h5py.Dataset, int, bool]] = {}
        self._blocks: OrderedDict[tuple[str, int], np.ndarray] = OrderedDict()
        self._bytes = 0

    def rows(self, name: str, lo: int, hi: int) -> np.ndarray:
        """A copy of rows lo:hi (0 <= lo <= hi <= length) of the dataset at path `name`."""
        step = self._table(name)[1]
        first, last = lo // step, max(hi - 1, lo) // step
        if first == last:
            return self._block(name, first)[lo - first * step : hi - first * step].copy()
        parts = [self._block(name, k) for k in range(first, last + 1)]
        return np.concatenate(parts)[lo - first * step : hi - first * step]

    def _table(self, name: str) -> tuple[h5py.Dataset, int, bool]:
        """The dataset, its rows per block and whether its chunks can be inflated here (by ISA-L)."""
        table = self._tables.get(name)
        if table is None:
            ds = self.h5[name]
            whole_rows = ds.chunks is not None and ds.chunks[1:] == ds.shape[1:]
            table = self._tables[name] = (
                ds,
                ds.chunks[0] if ds.chunks else _BLOCK,
                whole_rows and deflated(ds),
            )
        return table

    def _block(self, name: str, k: int) -> np.ndarray:
        key = (name, k)
        block = self._blocks.get(key)
        if block is not None:
            self._blocks.move_to_end(key)
            return block
        ds, step, inflatable = self._table(name)
        lo, hi = k * step, min((k + 1) * step, ds.shape[0])
        chunk = decode_chunk(ds, (lo, *(0,) * (ds.ndim - 1))) if inflatable and hi > lo else None
        block = self._blocks[key] = ds[lo:hi] if chunk is None else chunk[: hi - lo]
        self._bytes += block.nbytes
        while self._bytes > self.budget and len(self._blocks) > 1:
            _, old = self._blocks.popitem(last=False)
            self._bytes -= old.nbytes
        return block
