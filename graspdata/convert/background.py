"""Object masks by background subtraction against a plate of the empty scene (Cornell's backgrounds/)."""

from __future__ import annotations

import cv2
import numpy as np

THRESHOLD = 40  # largest per-channel difference (of 255) that still counts as background
OPEN = 5  # px: removes speckle and the thin seams a slightly moved board leaves
CLOSE = 15  # px: joins an object's parts across highlights


def align(background: np.ndarray, image: np.ndarray) -> np.ndarray:
    """The background shifted onto the image by phase correlation (the camera moves a little between shots)."""
    gray = [cv2.cvtColor(x, cv2.COLOR_RGB2GRAY).astype(np.float32) for x in (background, image)]
    (dx, dy), _ = cv2.phaseCorrelate(*gray)
    shift = np.float32([[1, 0, dx], [0, 1, dy]])
    h, w = image.shape[:2]
    return cv2.warpAffine(background, shift, (w, h), borderMode=cv2.BORDER_REPLICATE)


def _disc(size: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def foreground(image: np.ndarray, background: np.ndarray, threshold: int = THRESHOLD) -> np.ndarray:
    """Pixels that differ from the aligned background, cleaned up by a morphological opening and closing."""
    blur = [cv2.GaussianBlur(x, (5, 5), 0) for x in (image, align(background, image))]
    moving = (cv2.absdiff(*blur).max(axis=2) > threshold).astype(np.uint8)
    moving = cv2.morphologyEx(moving, cv2.MORPH_OPEN, _disc(OPEN))
    return cv2.morphologyEx(moving, cv2.MORPH_CLOSE, _disc(CLOSE))


def object_mask(image: np.ndarray, background: np.ndarray) -> np.ndarray | None:
    """The largest foreground component that does not touch the image border, holes filled; None if none.

    Both images are RGB uint8 of the same size. Border-touching components are edges of the table or
    people at the side of the scene, not the object on the board.
    """
    _, labels, stats, _ = cv2.connectedComponentsWithStats(foreground(image, background), connectivity=8)
    h, w = labels.shape
    x, y, bw, bh, area = stats.T
    inner = (x > 0) & (y > 0) & (x + bw < w) & (y + bh < h)
    inner[0] = False
    if not inner.any():
        return None
    best = np.flatnonzero(inner)[np.argmax(area[inner])]
    component = (labels == best).astype(np.uint8)
    contours, _ = cv2.findContours(component, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return cv2.drawContours(component, contours, -1, 1, thickness=cv2.FILLED).astype(bool)
