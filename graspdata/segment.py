"""Objects found from the support surface alone (no background plate): what stands off it or differs in colour.

The support is fitted from the depth (graspdata.support). Its flat pixels form the support region (the largest
connected flat area, holes filled). Inside it, a pixel belongs to an object when it stands more than
`RAISED` above the support, or when its colour differs from the local colour of the support around it by more
than `COLOUR` (CIELAB units, the largest channel): thin or dark objects that a Kinect barely sees in depth
(sunglasses, pens) still differ in colour. Each component is cleaned by a morphological opening and closing,
its holes filled; components that reach the edge of the support region (inset by `INSET`) are not objects
(table edges, the floor beyond them).
"""

from __future__ import annotations

import cv2
import numpy as np

from graspdata.support import Support

FLAT = 0.004  # m: a pixel this close to the support is support
RAISED = 0.005  # m: a pixel this far above it is an object
COLOUR = 25.0  # CIELAB difference from the support's local colour
WINDOW = 61  # px: the neighbourhood of the local support colour
INSET = 21  # px: objects lie this far inside the support region's outline
OPEN, CLOSE = 5, 15  # px: morphological clean-up


def _disc(size: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def filled(mask: np.ndarray) -> np.ndarray:
    """The mask with the holes of its outer contours filled."""
    m = mask.astype(np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return cv2.drawContours(np.zeros_like(m), contours, -1, 1, thickness=cv2.FILLED).astype(bool)


def support_region(height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(flat support pixels of the largest flat component, that component's region with its holes filled)."""
    flat = (np.abs(np.nan_to_num(height, nan=1.0)) < FLAT).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(flat, connectivity=4)
    if count < 2:
        return np.zeros(height.shape, bool), np.zeros(height.shape, bool)
    board = labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return board, filled(board)


def colour_outliers(rgb: np.ndarray, support: np.ndarray) -> np.ndarray:
    """(H, W) CIELAB difference of every pixel from the support's colour: the larger of its difference from
    the mean colour of the support pixels around it and from the median colour of all of them."""
    lab = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2LAB).astype(np.float32)
    weight = support.astype(np.float32)
    norm = cv2.blur(weight, (WINDOW, WINDOW)) + 1e-6
    local = np.stack([cv2.blur(lab[..., c] * weight, (WINDOW, WINDOW)) / norm for c in range(3)], -1)
    overall = np.median(lab[support], axis=0) if support.any() else lab.reshape(-1, 3).mean(0)
    return np.maximum(np.abs(lab - local).max(axis=-1), np.abs(lab - overall).max(axis=-1))


def candidates(rgb: np.ndarray, height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(object pixels inside the inset support region: raised above it or unlike its colour, cleaned up;
    the outline of that inset region)."""
    support, region = support_region(height)
    region = region.astype(np.uint8)
    region[[0, -1]] = 0  # the image's edge is the region's edge too
    region[:, [0, -1]] = 0
    inner = cv2.erode(region, _disc(INSET))
    found = inner.astype(bool) & ((np.nan_to_num(height) > RAISED) | (colour_outliers(rgb, support) > COLOUR))
    found = cv2.morphologyEx(found.astype(np.uint8), cv2.MORPH_OPEN, _disc(OPEN))
    found = cv2.morphologyEx(found, cv2.MORPH_CLOSE, _disc(CLOSE)).astype(bool) & inner.astype(bool)
    edge = inner.astype(bool) & ~cv2.erode(inner, np.ones((3, 3), np.uint8)).astype(bool)
    return found, edge


def objects(rgb: np.ndarray, height: np.ndarray, min_pixels: int = 50) -> np.ndarray:
    """(H, W) uint16 instance mask: the candidate components clear of the region's edge, largest first."""
    found, edge = candidates(rgb, height)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(found.astype(np.uint8), connectivity=8)
    area = stats[:, cv2.CC_STAT_AREA]
    keep = area >= min_pixels
    keep[0] = False
    keep[np.unique(labels[edge & found])] = False
    out = np.zeros(height.shape, np.uint16)
    for k, label in enumerate(np.flatnonzero(keep)[np.argsort(-area[keep], kind="stable")], 1):
        out[filled(labels == label) & (out == 0)] = k
    return out


def single_object(rgb: np.ndarray, depth: np.ndarray, support: Support) -> np.ndarray | None:
    """The largest object on the support of a one-object image (Cornell), None if nothing stands out."""
    mask = objects(rgb, support.height(depth))
    return mask == 1 if mask.any() else None
