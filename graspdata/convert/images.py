"""Decoding the image files of the datasets: 8-bit RGB and grey PNGs, single-channel TIFFs.

imagecodecs (libpng, libtiff) decodes in one call that releases the GIL, so the loading thread of a conversion
runs beside the writer, and gives RGB in RGB order (no BGR copy to convert). Anything it does not decode to
the expected layout (16-bit or palette PNGs, alpha, multi-page TIFFs, files it refuses) goes through OpenCV
or tifffile as before, so the result never depends on which decoder ran.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import imagecodecs
import numpy as np
import tifffile


def decode_rgb(data: bytes) -> np.ndarray | None:
    """An (H, W, 3) uint8 RGB image from PNG (or any OpenCV-readable) bytes; None when undecodable."""
    image = _png(data)
    if image is not None and image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3:
        return image
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return None if image is None else cv2.cvtColor(image, cv2.COLOR_BGR2RGB, dst=image)


def decode_grey(data: bytes) -> np.ndarray | None:
    """An (H, W) uint8 image from PNG (or any OpenCV-readable) bytes; None when undecodable."""
    image = _png(data)
    if image is not None and image.dtype == np.uint8 and image.ndim == 2:
        return image
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)


def _png(data: bytes) -> np.ndarray | None:
    if not data.startswith(b"\x89PNG"):
        return None
    try:
        return imagecodecs.png_decode(data)
    except Exception:  # a damaged file: OpenCV has its say next
        return None


def read_tiff(path: Path) -> np.ndarray:
    """A TIFF's image, squeezed, as tifffile.imread gives it (tifffile decides, and raises, for anything that
    libtiff does not decode to one 2-D image)."""
    try:
        image = np.squeeze(imagecodecs.tiff_decode(path.read_bytes(), index=None))  # all pages, as tifffile
    except Exception:  # unreadable or damaged: tifffile decides (and names the problem)
        image = None
    if image is None or image.ndim != 2:
        image = np.squeeze(tifffile.imread(path))
    return image
