"""Decoded images of one file, cached per process in bounded memory and decoded only where a window needs them.

A canvas holds one image (row b of a chunked (B, H, W[, C]) dataset) at full size; its tiles (the dataset's
chunks: 64 x 64 in a lazy file's bases, the whole image in /samples) are inflated by the first read whose
window needs them. Canvases live in a least-recently-used map bounded by their bytes, so reading a window of
an image already seen costs a slice and no decoding. Not shared between threads.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from dataclasses import dataclass

import h5py
import numpy as np

from graspdata.chunks import decode_chunk, deflated
from graspdata.errors import GraspDataError

IMAGE_CACHE_BYTES = 256 << 20  # canvases kept per file and process (an image over the bound is still read)
CACHE_ENV = "GRASPKIT_IMAGE_CACHE_MB"  # overrides IMAGE_CACHE_BYTES, in MiB (0: decode every read)


def cache_budget() -> int:
    """Bytes of canvases per file and process: $GRASPKIT_IMAGE_CACHE_MB MiB when set, else IMAGE_CACHE_BYTES."""
    text = os.environ.get(CACHE_ENV, "").strip()
    if not text:
        return IMAGE_CACHE_BYTES
    if not text.isdigit():
        raise GraspDataError(f"{CACHE_ENV}={text!r}: expected a whole number of MiB, 0 or more")
    return int(text) << 20


@dataclass
class _Canvas:
    image: np.ndarray  # (H, W[, C]); only the tiles marked done hold data
    done: np.ndarray  # (tiles down, tiles across) bool
    complete: bool = False  # every tile done


@dataclass
class _Images:
    """An image dataset and the facts a read needs, looked up once (h5py property reads cost microseconds)."""

    ds: h5py.Dataset
    tile: tuple[int, int]
    inflatable: bool  # its chunks can be inflated here (else h5py reads them)


class ImageCache:
    """Windows of the images of chunked (B, H, W[, C]) datasets, through an LRU of decoded canvases."""

    def __init__(self, h5: h5py.File, budget: int | None = None):
        self.h5 = h5
        self.budget = cache_budget() if budget is None else budget
        self._datasets: dict[str, _Images] = {}
        self._canvases: OrderedDict[tuple[str, int], _Canvas] = OrderedDict()
        self._bytes = 0

    def window(self, name: str, b: int, rows: slice, cols: slice) -> np.ndarray:
        """image[rows, cols] of row b of the dataset at `name` (a view into the cache: copy before changing)."""
        images = self._images(name)
        canvas = self._canvas(name, images, b)
        if not canvas.complete:
            th, tw = images.tile
            r0, c0 = rows.start // th, cols.start // tw
            done = canvas.done[r0 : (rows.stop - 1) // th + 1, c0 : (cols.stop - 1) // tw + 1]
            if not done.all():
                for r, c in zip(*np.nonzero(~done), strict=True):
                    _decode(images, b, canvas, r0 + int(r), c0 + int(c))
                canvas.complete = bool(canvas.done.all())
        return canvas.image[rows, cols]

    def _images(self, name: str) -> _Images:
        images = self._datasets.get(name)
        if images is None:
            ds = self.h5[name]
            tile = tuple(ds.chunks[1:3]) if ds.chunks else tuple(ds.shape[1:3])
            inflatable = deflated(ds) and ds.chunks[0] == 1
            images = self._datasets[name] = _Images(ds, tile, inflatable)
        return images

    def _canvas(self, name: str, images: _Images, b: int) -> _Canvas:
        key = (name, b)
        canvas = self._canvases.get(key)
        if canvas is not None:
            self._canvases.move_to_end(key)
            return canvas
        ds = images.ds
        (th, tw), (h, w) = images.tile, ds.shape[1:3]
        canvas = _Canvas(np.empty(ds.shape[1:], ds.dtype), np.zeros((-(-h // th), -(-w // tw)), bool))
        self._canvases[key] = canvas
        self._bytes += canvas.image.nbytes
        while self._bytes > self.budget and len(self._canvases) > 1:
            _, old = self._canvases.popitem(last=False)
            self._bytes -= old.image.nbytes
        return canvas


def _decode(images: _Images, b: int, canvas: _Canvas, r: int, c: int) -> None:
    """Fill tile (r, c) of a canvas from row b of its dataset."""
    ds = images.ds
    (th, tw), (h, w) = images.tile, canvas.image.shape[:2]
    v0, u0 = r * th, c * tw
    v1, u1 = min(v0 + th, h), min(u0 + tw, w)
    tile = decode_chunk(ds, (b, v0, u0, *(0,) * (ds.ndim - 3))) if images.inflatable else None
    if tile is None:
        ds.read_direct(canvas.image, np.s_[b, v0:v1, u0:u1], np.s_[v0:v1, u0:u1])
    else:
        canvas.image[v0:v1, u0:u1] = tile[0, : v1 - v0, : u1 - u0]
    canvas.done[r, c] = True
