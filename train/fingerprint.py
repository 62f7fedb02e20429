"""Fingerprints of unified files (path, size, content id): a resumed run checks that it reads the files it started
with, and train.data.overlap recognises one file under two names.

The content id is a sha256 of everything a file holds except its image pixels: every attribute, the values of
every dataset that is not an image (ids, grasps, camera, splits, log, lazy matrices) and, for each image dataset,
its shape, type and stored bytes. So it costs a read of the labels, not of the images, and a relabelled,
re-split or re-converted file gets a new id; an in-place edit of pixels that keeps their compressed size does not.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from graspdata.format import GraspFile

BLOCK = 1 << 20  # rows hashed per read


def _attrs(obj: h5py.HLObject) -> str:
    """An object's attributes as canonical text."""
    items = {key: np.asarray(value).tolist() for key, value in obj.attrs.items()}
    return json.dumps(items, sort_keys=True, default=lambda v: v.decode() if isinstance(v, bytes) else str(v))


def _is_image(ds: h5py.Dataset, size: tuple[int, ...]) -> bool:
    """A per-sample image under /samples: (N, H, W, ...) of the file's image size."""
    return ds.name.startswith("/samples/") and ds.ndim >= 3 and tuple(ds.shape[1:3]) == size


def _values(h: Any, ds: h5py.Dataset) -> None:
    """Feed a dataset's values to the hash, BLOCK rows at a time."""
    if ds.shape == ():
        h.update(repr(ds[()]).encode())
        return
    strings = h5py.check_string_dtype(ds.dtype) is not None
    view = ds.asstr() if strings else ds
    for lo in range(0, ds.shape[0], BLOCK):
        block = view[lo : lo + BLOCK]
        h.update("\0".join(block.tolist()).encode() if strings else np.ascontiguousarray(block).tobytes())


def content_id(h5: h5py.File) -> str:
    """The sha256 (hex) of an open unified file's content, its image pixels excepted (the module's docstring)."""
    h = hashlib.sha256(_attrs(h5).encode())
    size = tuple(int(v) for v in h5.attrs.get("image_size", ()))
    objects: list[tuple[str, h5py.HLObject]] = []
    h5.visititems(lambda name, obj: objects.append((name, obj)))
    for name, obj in sorted(objects, key=lambda item: item[0]):
        h.update(f"\0{name}\0{_attrs(obj)}".encode())
        if not isinstance(obj, h5py.Dataset):
            continue
        h.update(f"{obj.shape}{obj.dtype}".encode())
        if _is_image(obj, size):
            h.update(str(obj.id.get_storage_size()).encode())
        else:
            _values(h, obj)
    return h.hexdigest()


def fingerprint(f: GraspFile) -> dict[str, Any]:
    """{path, size (bytes), content_id} of an open unified file."""
    return {"path": str(f.path), "size": Path(f.path).stat().st_size, "content_id": content_id(f.h5)}
