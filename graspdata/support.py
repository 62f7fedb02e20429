"""The surface the objects stand on, fitted from the depth image itself, and every pixel's height above it.

Every network, baseline and peer reads its height channel from here, so Cornell's `range` images, Jacquard's
tilted tables and a user's own camera all go through one rule (docs/geometry.md):

- with the intrinsics K of a `camera_z` image: a plane in camera coordinates, and the height is the metric
  distance above it (toward the camera);
- otherwise: a smooth surface over the pixels, depth(u, v) = sqrt(q(x, y)) / (1 + b1 x + b2 y) with q a
  quadratic and (x, y) the pixel coordinates normalised by half the longer image side. That family holds the
  depth of a plane exactly for `camera_z` depth (1 / depth is affine in the pixel), for the range from the
  camera and for the range from any other point (Cornell's robot base), so the fit needs no camera. The
  height is the surface's depth minus the pixel's depth, in metres along the depth's own measure.

Both fits are robust to what stands on the support: a seeded RANSAC plane picks the dominant surface, then
iteratively reweighted Gauss-Newton steps with Cauchy weights, their scale shrinking to a few millimetres,
fit it to every pixel that agrees. Normalised coordinates make the surface fit scale-free: an image resized
by any factor gives the same heights at the same places.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POINTS = 3000  # pixels sampled on a regular grid for a fit
HYPOTHESES = 128  # RANSAC plane hypotheses
SCHEDULE = ((0.01, 20), (0.004, 40))  # (m, steps): the Cauchy weight's scale and the steps taken at it
CONVERGED = 1e-5  # a step that lowers the robust cost by less than this fraction ends its stage
MIN_POINTS = 50  # fewer valid depths than this: no surface can be fitted


class NoSupport(ValueError):
    """The depth image has too few valid pixels to fit a support surface."""


@dataclass(frozen=True)
class Support:
    """A fitted support: `plane` (n . X + d = 0 in camera coordinates, n toward the camera; K known) or
    `surface` (8 coefficients over normalised pixel coordinates of an image of `size`)."""

    model: str
    params: tuple[float, ...]
    size: tuple[int, int]
    K: tuple[tuple[float, ...], ...] | None = None

    def height(
        self, depth: np.ndarray, u: np.ndarray | None = None, v: np.ndarray | None = None
    ) -> np.ndarray:
        """Height (m, float32) of depth values at pixel coordinates (u, v); the whole image grid when u and
        v are None. NaN depth gives NaN height."""
        depth = np.asarray(depth, np.float64)
        if u is None or v is None:
            v, u = np.indices(depth.shape, dtype=np.float64)
        u, v = np.asarray(u, np.float64), np.asarray(v, np.float64)
        if self.model == "plane":
            n, d = np.asarray(self.params[:3]), self.params[3]
            rays = _rays(np.asarray(self.K), u, v)
            return ((rays @ n) * depth + d).astype(np.float32)
        x, y = normalised(u, v, self.size)
        return (_surface(np.asarray(self.params), x, y) - depth).astype(np.float32)

    def support_depth(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The depth (the image's own measure) at which pixels (u, v) would see the support."""
        u, v = np.asarray(u, np.float64), np.asarray(v, np.float64)
        if self.model == "plane":
            n, d = np.asarray(self.params[:3]), self.params[3]
            with np.errstate(divide="ignore", invalid="ignore"):
                return -d / (_rays(np.asarray(self.K), u, v) @ n)
        return _surface(np.asarray(self.params), *normalised(u, v, self.size))

    def resized(self, size: tuple[int, int]) -> Support:
        """The same support for the image resampled to `size` (H, W), its aspect ratio kept."""
        if self.model == "surface":
            return Support(self.model, self.params, (int(size[0]), int(size[1])))
        scale = size[1] / self.size[1]
        K = np.asarray(self.K, np.float64).copy()
        K[:2] *= scale
        K[:2, 2] = (np.asarray(self.K)[:2, 2] + 0.5) * scale - 0.5
        return Support(self.model, self.params, (int(size[0]), int(size[1])), _tuple(K))


def fit_support(
    depth: np.ndarray, K: np.ndarray | None = None, depth_kind: str = "camera_z", seed: int = 0
) -> Support:
    """The support of a depth image (m, NaN or <= 0 = missing): a plane with K and camera_z depth, a surface
    over the pixels otherwise. Raises NoSupport when too few pixels are valid."""
    depth = np.asarray(depth, np.float64)
    size = (int(depth.shape[0]), int(depth.shape[1]))
    u, v, z = _samples(depth)
    rng = np.random.default_rng(seed)
    if K is not None and np.isfinite(K).all() and depth_kind == "camera_z":
        K = np.asarray(K, np.float64)
        points = _rays(K, u, v) * z[:, None]
        return Support("plane", _fit_plane(points, rng), size, _tuple(K))
    x, y = normalised(u, v, size)
    return Support("surface", _fit_surface(x, y, z, rng), size)


def support_height(
    depth: np.ndarray,
    K: np.ndarray | None = None,
    depth_kind: str = "camera_z",
    fit_on: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) float32 height above the support of every pixel of `depth`; the fit reads `fit_on` (for
    example the raw depth with its holes) when given, else `depth`."""
    support = fit_support(depth if fit_on is None else fit_on, K, depth_kind)
    return support.height(depth)


def normalised(u: np.ndarray, v: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates about the image centre, divided by half the longer side."""
    h, w = size
    half = max(h, w) / 2
    return (u - (w - 1) / 2) / half, (v - (h - 1) / 2) / half


def _tuple(K: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(a) for a in row) for row in K)


def _samples(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, depth) of the valid pixels of a regular grid of about POINTS pixels."""
    h, w = depth.shape
    step = max(1, round(float(np.sqrt(h * w / POINTS))))
    vv, uu = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    z = depth[vv, uu].ravel()
    ok = np.isfinite(z) & (z > 0)
    if np.count_nonzero(ok) < MIN_POINTS:
        ok = np.isfinite(depth) & (depth > 0)
        if np.count_nonzero(ok) < MIN_POINTS:
            raise NoSupport(f"only {np.count_nonzero(ok)} valid depth pixels; a support needs {MIN_POINTS}")
        vv, uu = np.nonzero(ok)
        return uu.astype(np.float64), vv.astype(np.float64), depth[vv, uu]
    return uu.ravel()[ok].astype(np.float64), vv.ravel()[ok].astype(np.float64), z[ok]


def _rays(K: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame directions with z = 1 through pixels (u, v)."""
    x = (u - K[0, 2]) / K[0, 0]
    y = (v - K[1, 2]) / K[1, 1]
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def _ransac(points: np.ndarray, rng: np.random.Generator, tolerance: float) -> np.ndarray:
    """(4,) plane (n, d), |n| = 1, with the most of (N, 3) points within `tolerance` of it."""
    picks = rng.integers(0, len(points), size=(HYPOTHESES, 3))
    a, b, c = points[picks[:, 0]], points[picks[:, 1]], points[picks[:, 2]]
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    good = length > 1e-12
    normals, a = normals[good] / length[good, None], a[good]
    offsets = -(normals * a).sum(1)
    counts = (np.abs(points @ normals.T + offsets) < tolerance).sum(0)
    best = int(np.argmax(counts))
    return np.r_[normals[best], offsets[best]]


def _cauchy(residual: np.ndarray, scale: float) -> np.ndarray:
    return 1.0 / (1.0 + (residual / scale) ** 2)


def _fit_plane(points: np.ndarray, rng: np.random.Generator) -> tuple[float, ...]:
    """A plane through the dominant surface of (N, 3) camera-frame points, normal toward the camera."""
    plane = _ransac(points, rng, max(0.01 * float(np.median(points[:, 2])), 0.005))
    for scale, _ in SCHEDULE:
        for _ in range(3):
            w = _cauchy(points @ plane[:3] + plane[3], scale)
            centre = (w[:, None] * points).sum(0) / w.sum()
            spread = (w[:, None] * (points - centre)).T @ (points - centre)
            normal = np.linalg.eigh(spread)[1][:, 0]
            plane = np.r_[normal, -normal @ centre]
    if plane[3] < 0:  # the camera (origin) on the positive side: raised points read positive
        plane = -plane
    return tuple(float(p) for p in plane)


def _quadratic(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=-1)


def _surface(params: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    q = _quadratic(x, y) @ params[:6]
    return np.sqrt(np.maximum(q, 1e-12)) / (1.0 + params[6] * x + params[7] * y)


def _fit_surface(x: np.ndarray, y: np.ndarray, z: np.ndarray, rng: np.random.Generator) -> tuple[float, ...]:
    """The 8 coefficients of the surface through the dominant support of samples z(x, y)."""
    tolerance = max(0.01 * float(np.median(z)), 0.005)
    plane = _ransac_height(x, y, z, rng, tolerance)
    near = np.abs(z - (plane[0] + plane[1] * x + plane[2] * y)) < tolerance
    m = _quadratic(x, y)
    params = np.r_[np.linalg.lstsq(m[near], z[near] ** 2, rcond=None)[0], 0.0, 0.0]
    damping = 1e-3
    for scale, steps in SCHEDULE:
        for _ in range(steps):
            params, damping, gain = _levenberg_marquardt(params, damping, m, x, y, z, scale)
            if gain < CONVERGED:
                break
    return tuple(float(p) for p in params)


def _ransac_height(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, rng: np.random.Generator, tolerance: float
) -> np.ndarray:
    """(c0, c1, c2) of the depth plane z = c0 + c1 x + c2 y that the most samples agree with."""
    picks = rng.integers(0, len(z), size=(HYPOTHESES, 3))
    a = np.stack([np.ones((HYPOTHESES, 3)), x[picks], y[picks]], axis=-1)
    good = np.abs(np.linalg.det(a)) > 1e-9
    coeffs = np.linalg.solve(a[good], z[picks][good][..., None])[..., 0]
    design = np.stack([np.ones_like(x), x, y], axis=1)
    counts = (np.abs(z[:, None] - design @ coeffs.T) < tolerance).sum(0)
    return coeffs[int(np.argmax(counts))]


def _residual(params: np.ndarray, m: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray):
    """(residual, prediction, sqrt(q), linear denominator) of the surface at the samples."""
    root = np.sqrt(np.maximum(m @ params[:6], 1e-12))
    lin = 1.0 + params[6] * x + params[7] * y
    pred = root / lin
    return z - pred, pred, root, lin


def _levenberg_marquardt(
    params: np.ndarray,
    damping: float,
    m: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    scale: float,
) -> tuple[np.ndarray, float, float]:
    """One Cauchy-weighted Levenberg-Marquardt step of the surface's coefficients (kept only if it lowers the
    robust cost), the next damping, and the fraction of the cost the step removed."""
    residual, pred, root, lin = _residual(params, m, x, y, z)
    jac = np.concatenate(
        [m / (2 * root * lin)[:, None], -(pred / lin)[:, None] * np.stack([x, y], 1)], axis=1
    )
    w = _cauchy(residual, scale)
    normal, gradient = jac.T @ (w[:, None] * jac), jac.T @ (w * residual)
    cost = np.log1p((residual / scale) ** 2).sum()
    for _ in range(8):
        a = normal + damping * np.diag(np.diag(normal) + 1e-12)
        trial = params + np.linalg.solve(a, gradient)
        new = np.log1p((_residual(trial, m, x, y, z)[0] / scale) ** 2).sum()
        if new < cost:
            return trial, max(damping / 3, 1e-9), (cost - new) / max(cost, 1e-12)
        damping *= 4
    return params, damping, 0.0
