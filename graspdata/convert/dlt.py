"""Camera recovery from 3-D points and the pixels they were seen at: normalised DLT, RQ decomposition.

Pixel coordinates are (u, v) = (column, row) with pixel centres at integers, so the recovered K follows the
project's convention. Units of the pose are those of the points given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIT_POINTS = 50_000  # points used for the linear fit (an even stride); the error is measured on all of them


@dataclass
class CameraFit:
    """A pinhole camera x ~ K [R | -R C] X fitted to point/pixel pairs."""

    K: np.ndarray  # (3, 3), K[2, 2] = 1
    R: np.ndarray  # (3, 3) world -> camera rotation
    centre: np.ndarray  # (3,) camera centre in world coordinates
    rms: float  # RMS reprojection error, pixels

    @property
    def pose(self) -> np.ndarray:
        """Camera-to-world 4x4 transform."""
        pose = np.eye(4)
        pose[:3, :3] = self.R.T
        pose[:3, 3] = self.centre
        return pose

    @property
    def P(self) -> np.ndarray:
        return self.K @ np.hstack([self.R, -self.R @ self.centre[:, None]])

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Distance of each point along the optical axis (camera z)."""
        return (np.asarray(points, np.float64) - self.centre) @ self.R[2]

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) pixel coordinates of (N, 3) points."""
        h = _homogeneous(points) @ self.P.T
        return h[:, :2] / h[:, 2:]


def _normaliser(x: np.ndarray) -> np.ndarray:
    """Hartley's similarity: centroid to the origin, mean distance sqrt(dim)."""
    dim = x.shape[1]
    mean = x.mean(axis=0)
    scale = np.sqrt(dim) / max(np.linalg.norm(x - mean, axis=1).mean(), 1e-12)
    t = np.eye(dim + 1)
    t[:dim, :dim] *= scale
    t[:dim, dim] = -scale * mean
    return t


def _homogeneous(x: np.ndarray) -> np.ndarray:
    return np.hstack([x, np.ones((len(x), 1))])


def dlt(points: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """The 3x4 projection matrix that best maps `points` (N, 3) to `pixels` (N, 2), by normalised DLT."""
    t3, t2 = _normaliser(points), _normaliser(pixels)
    x = _homogeneous(points) @ t3.T
    uv = _homogeneous(pixels) @ t2.T
    zeros = np.zeros_like(x)
    a = np.vstack(
        [
            np.hstack([x, zeros, -uv[:, :1] * x]),
            np.hstack([zeros, x, -uv[:, 1:2] * x]),
        ]
    )
    p = np.linalg.svd(a, full_matrices=False)[2][-1].reshape(3, 4)
    return np.linalg.inv(t2) @ p @ t3


def rq(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """m = U Q with U upper triangular (positive diagonal) and Q orthonormal."""
    q, r = np.linalg.qr(np.flipud(m).T)
    u = np.flipud(np.fliplr(r.T))
    q = np.flipud(q.T)
    signs = np.diag(np.sign(np.diag(u)))
    return u @ signs, signs @ q


def decompose(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, R (world -> camera, a proper rotation) and the camera centre of a projection matrix."""
    p = p / np.linalg.norm(p[2, :3])
    if np.linalg.det(p[:, :3]) < 0:
        p = -p
    k, r = rq(p[:, :3])
    centre = -np.linalg.solve(p[:, :3], p[:, 3])
    return k / k[2, 2], r, centre


def fit_camera(points: np.ndarray, pixels: np.ndarray) -> CameraFit:
    """Fit a pinhole camera; with fewer than 6 usable pairs the fit has rms = inf."""
    points = np.asarray(points, np.float64)
    pixels = np.asarray(pixels, np.float64)
    if len(points) < 6:
        return CameraFit(np.full((3, 3), np.nan), np.full((3, 3), np.nan), np.full(3, np.nan), np.inf)
    step = max(1, len(points) // FIT_POINTS)
    k, r, centre = decompose(dlt(points[::step], pixels[::step]))
    fit = CameraFit(k, r, centre, np.inf)
    with np.errstate(all="ignore"):
        error = np.linalg.norm(fit.project(points) - pixels, axis=1)
        rms = float(np.sqrt(np.mean(error**2)))
    fit.rms = rms if np.isfinite(rms) and (fit.depth(points) > 0).all() else np.inf
    return fit
