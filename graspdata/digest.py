"""A sample's content digest: what tells a re-converted or resampled sample from the one a result was made on."""

from __future__ import annotations

import hashlib

import h5py
import numpy as np


def sample_digest(h5: h5py.File, i: int) -> str:
    """sha256 (16 hex digits) of sample i's image size, RGB and depth bytes in an open unified file."""
    rgb, depth = h5["samples/rgb"][i], h5["samples/depth"][i]
    digest = hashlib.sha256(np.asarray(rgb.shape[:2], np.int64).tobytes())
    digest.update(np.ascontiguousarray(rgb, np.uint8).tobytes())
    digest.update(np.ascontiguousarray(depth, np.float32).tobytes())
    return digest.hexdigest()[:16]
