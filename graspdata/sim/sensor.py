"""A structured-light (Kinect v1) depth sensor model, after simkinect (Barron & Malik 2013, Handa et al. 2014).

Clean camera_z depth -> disparity d = f b / z (f = K's fx, b = projector baseline along the camera's +x) with
random per-pixel sub-pixel shifts and disparity noise (so depth noise grows as z^2), quantised to 1/8 px.
Pixels the projector cannot see (its shadow beside raised objects, on the side away from it), out of range,
at depth edges or without enough consistent dots of the projected pattern in a 9x9 window become holes; the
others take the disparity of the nearest surviving dot within 3 px, as the sensor's block matching does.
Output: float32 metres, NaN = missing; every value is f b / (k / 8) for an integer k.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

PATTERN_SEED = 2013  # the projected dot pattern is one fixed pattern, as a real projector's
DOT_CELL = 3  # one dot per 3x3 cell


@functools.cache
def dot_cells(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of the projector's dot in every 3x3 cell (a fixed pattern); -1 where it falls outside."""
    rng = np.random.default_rng(PATTERN_SEED)
    rows, cols = -(-height // DOT_CELL), -(-width // DOT_CELL)
    dy, dx = rng.integers(0, DOT_CELL, (2, rows, cols))
    r = np.arange(rows)[:, None] * DOT_CELL + dy
    c = np.arange(cols)[None, :] * DOT_CELL + dx
    outside = (r >= height) | (c >= width)
    return np.where(outside, -1, r), np.where(outside, -1, c)


@functools.cache
def _pixels(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of every pixel (float32)."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    return v, u


def projector_shadow(disparity: np.ndarray) -> np.ndarray:
    """Pixels hidden from a projector at +baseline along x (a scanline test).

    Pixel u of a row is lit from projector column u - d(u); a pixel to its right lit from a smaller column
    is nearer (larger d) and stands between it and the projector.
    """
    h, w = disparity.shape
    column = np.arange(w)[None, :] - disparity
    right_min = np.minimum.accumulate(column[:, ::-1], axis=1)[:, ::-1]
    beyond = np.full((h, w), np.inf)
    beyond[:, :-1] = right_min[:, 1:]
    return column > beyond


@dataclass(frozen=True)
class StructuredLight:
    """Kinect-v1-like depth; per scene it draws the disparity noise and the share of unseen dots."""

    baseline: float = 0.075  # m, projector to camera along the camera's +x
    subpixel: int = 8  # disparity steps per pixel
    shift_std: float = 0.5  # px, random per-pixel sub-pixel shifts
    disparity_noise: tuple[float, float] = (0.03, 0.1)  # px, range of the scene's noise std
    dot_dropout: tuple[float, float] = (0.0, 0.015)  # range of the scene's share of unseen dots (speckle)
    window: int = 9  # px, side of the dot-consistency window
    inlier: float = 0.1  # px of distance-weighted disparity deviation a consistent dot may have
    fill_radius: float = 3.0  # px a surviving dot's disparity spreads
    edge_threshold: float = 0.5  # px of disparity step that makes a depth edge
    edge_dropout: float = 0.3  # share of edge pixels dropped
    min_range: float = 0.4  # m
    max_range: float = 4.0  # m

    def apply(self, depth: np.ndarray, rng: np.random.Generator, K: np.ndarray) -> tuple[np.ndarray, dict]:
        """Sensor depth (float32 m, NaN holes) of clean camera_z depth, and the scene's drawn parameters."""
        noise, dropout = rng.uniform(*self.disparity_noise), rng.uniform(*self.dot_dropout)
        fb = float(K[0, 0]) * self.baseline
        clean = fb / np.where(np.isfinite(depth) & (depth > 0), depth, np.inf).astype(np.float64)
        disparity = self._shifted(clean, rng) + rng.standard_normal(depth.shape, dtype=np.float32) * noise
        disparity = np.round(disparity * self.subpixel) / self.subpixel
        invalid = projector_shadow(clean) | ~self._in_range(disparity, fb)
        seen = rng.random(depth.shape) >= dropout
        measured = self._fill(disparity, self._consistent(disparity, ~invalid, seen))
        measured[invalid | self._edges(clean, rng)] = np.nan
        drawn = {"disparity_noise": round(float(noise), 4), "dot_dropout": round(float(dropout), 4)}
        return (fb / measured).astype(np.float32), drawn

    def _in_range(self, disparity: np.ndarray, fb: float) -> np.ndarray:
        with np.errstate(divide="ignore"):
            z = fb / disparity
        return (disparity > 0) & (z >= self.min_range) & (z <= self.max_range)

    def _shifted(self, disparity: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Disparity resampled at per-pixel Gaussian offsets; pixels reading any invalid neighbour get 0."""
        v, u = _pixels(*disparity.shape)
        du, dv = rng.standard_normal((2, *disparity.shape), dtype=np.float32) * np.float32(self.shift_std)
        maps = (u + du, v + dv)
        out = cv2.remap(
            disparity.astype(np.float32), *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        whole = cv2.remap(
            (disparity > 0).astype(np.float32), *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return np.where(whole > 0.999, out, 0.0).astype(np.float64)

    def _consistent(self, disparity: np.ndarray, valid: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """Seen dots whose window holds enough seen, valid dots that agree with the window's mean disparity.

        simkinect's test, computed on the dot grid: the dots in a dot's window lie in the cells around it.
        """
        r = self.window // 2
        box = (self.window, self.window)
        total = cv2.boxFilter(np.where(valid, disparity, 0).astype(np.float32), -1, box, normalize=False)
        count = cv2.boxFilter(valid.astype(np.float32), -1, box, normalize=False)
        rows, cols = dot_cells(*disparity.shape)
        present = rows >= 0
        y, x = np.where(present, rows, 0), np.where(present, cols, 0)
        good = present & seen[y, x] & valid[y, x]
        mean = total[y, x] / np.maximum(count[y, x], 1)
        reach = -(-(r + DOT_CELL - 1) // DOT_CELL)  # cells a window spans either side of its dot's cell
        grids = [
            np.pad(g, reach, constant_values=c) for g, c in ((y, -99), (x, -99), (present, 0), (good, 0))
        ]
        grids.append(np.pad(disparity[y, x], reach))
        h, w = rows.shape
        dots = agreeing = usable = 0
        for a in range(2 * reach + 1):
            for b in range(2 * reach + 1):
                qy, qx, there, ok, d = (g[a : a + h, b : b + w] for g in grids)
                dy, dx = qy - y, qx - x
                inside = there & (np.abs(dy) <= r) & (np.abs(dx) <= r)
                weight = 1.0 / np.maximum(1.0, 1.44 * (dy**2 + dx**2))
                dots = dots + inside
                usable = usable + (inside & ok)
                agreeing = agreeing + (inside & ok & (np.abs(d - mean) * weight < self.inlier))
        keep = good & (usable > dots / 1.2) & (agreeing > dots / 1.2)
        out = np.zeros(disparity.shape, bool)
        out[y[keep], x[keep]] = True
        return out

    def _fill(self, disparity: np.ndarray, kept: np.ndarray) -> np.ndarray:
        """Each pixel takes the disparity of the nearest kept dot within fill_radius, NaN without one."""
        r = int(self.fill_radius)
        dy, dx = (a.ravel() for a in np.mgrid[-r : r + 1, -r : r + 1])
        near = dy**2 + dx**2 <= self.fill_radius**2
        order = np.argsort(dy[near] ** 2 + dx[near] ** 2, kind="stable")
        h, w = disparity.shape
        d, source = np.pad(disparity, r), np.pad(kept, r)
        out = np.full((h, w), np.nan)
        todo = np.ones((h, w), bool)
        for oy, ox in zip(dy[near][order], dx[near][order], strict=True):
            window = (slice(r + oy, r + oy + h), slice(r + ox, r + ox + w))
            take = todo & source[window]
            np.copyto(out, d[window], where=take)
            todo &= ~take
        return out

    def _edges(self, disparity: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A random share of the pixels on and beside depth edges (disparity steps above the threshold)."""
        d = np.where(np.isfinite(disparity), disparity, 0).astype(np.float32)
        kernel = np.ones((3, 3), np.uint8)
        edge = (cv2.dilate(d, kernel) - cv2.erode(d, kernel)) > self.edge_threshold
        return edge & (rng.random(d.shape) < self.edge_dropout)
