"""A pinhole RGB-D camera over the table: intrinsics, pose, rendering, metric depth and a depth noise model.

Conventions: integer pixel coordinates are pixel centres, so a centred principal point is (W/2 - 0.5,
H/2 - 0.5). The camera frame is OpenCV's (x right, y down, z along the optical axis); `Camera.pose` maps it
to the world. Depth is `camera_z`, the distance along the optical axis.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from graspdata.sim.world import World, quiet

GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL camera axes (y up, z backward) from OpenCV's
# Light from straight above: oblique light darkens half of PyBullet's box table (see World._table_visual).
LIGHT = {"lightDirection": [0.0, 0.0, 1.0], "lightSpecularCoeff": 0.05, "shadow": 0}
PRIME_SIZE = 8  # px, the render that sets the EGL renderer's shadow map up for a new light


@dataclass(frozen=True)
class CameraConfig:
    """Kinect-V2-like defaults: 70.6 deg horizontal field of view, 0.7 m above the table, looking down."""

    width: int = 640
    height: int = 480
    hfov_deg: float = 70.6
    height_m: float = 0.7
    near: float = 0.1
    far: float = 2.0
    position_jitter: float = 0.0  # std (m) of the eye position
    target_jitter: float = 0.0  # std (m) of the looked-at point in the table plane
    yaw_jitter_deg: float = 0.0  # half-range of a uniform rotation about the optical axis

    def jittered(self) -> CameraConfig:
        """The same camera with a modest random pose (2 cm eye, 2 cm target, +-10 deg yaw)."""
        return replace(self, position_jitter=0.02, target_jitter=0.02, yaw_jitter_deg=10.0)


@dataclass
class Frame:
    """One rendered view: RGB, metric depth (camera_z, float32 m) and the body id per pixel (-1 = none)."""

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world pose (OpenCV axes) of a camera at `eye` looking at `target`, `up` = image up."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(-up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = eye
    return pose


def intrinsics(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """Square-pixel pinhole K with a centred principal point (pixel-centre convention)."""
    f = width / 2 / np.tan(np.deg2rad(hfov_deg) / 2)
    return np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1]])


@dataclass
class Camera:
    K: np.ndarray
    pose: np.ndarray
    width: int
    height: int
    near: float = 0.1
    far: float = 2.0

    @classmethod
    def from_config(cls, config: CameraConfig, rng: np.random.Generator | None = None) -> Camera:
        """The configured camera; a generator draws its jitter (none without one or with zero jitter)."""
        eye = np.array([0.0, 0.0, config.height_m])
        target = np.zeros(3)
        yaw = 0.0
        if rng is not None:
            eye += rng.normal(0.0, config.position_jitter, 3)
            target[:2] += rng.normal(0.0, config.target_jitter, 2)
            yaw = np.deg2rad(rng.uniform(-config.yaw_jitter_deg, config.yaw_jitter_deg))
        up = (-np.sin(yaw), np.cos(yaw), 0.0)
        K = intrinsics(config.width, config.height, config.hfov_deg)
        return cls(K, look_at(eye, target, up), config.width, config.height, config.near, config.far)

    @property
    def size(self) -> tuple[int, int]:
        return self.height, self.width

    @property
    def focal(self) -> float:
        """Mean focal length in pixels (for converting lengths in the image plane)."""
        return float((self.K[0, 0] + self.K[1, 1]) / 2)

    def resized(self, width: int) -> Camera:
        """The same view (pose, field of view) with an image `width` pixels wide, the aspect ratio kept."""
        scale = width / self.width
        K = self.K.copy()
        K[:2] *= scale
        K[:2, 2] = (self.K[:2, 2] + 0.5) * scale - 0.5  # pixel centres stay at integers
        height = max(1, round(self.height * scale))
        return Camera(K, self.pose.copy(), width, height, self.near, self.far)

    def view_matrix(self) -> list[float]:
        """PyBullet's view matrix (world -> OpenGL camera), column-major."""
        return np.linalg.inv(self.pose @ GL_FROM_CV).flatten(order="F").tolist()

    def projection_matrix(self, shift: tuple[float, float] = (0.0, 0.0)) -> list[float]:
        """OpenGL projection that reproduces K exactly (pixel centres at integers), column-major.

        `shift` moves the principal point (pixels) to cancel a renderer's own sampling offset.
        """
        (fx, _, cx), (_, fy, cy), _ = self.K
        cx, cy = cx + shift[0], cy + shift[1]
        w, h, n, f = self.width, self.height, self.near, self.far
        proj = np.array(
            [
                [2 * fx / w, 0, 1 - 2 * (cx + 0.5) / w, 0],
                [0, 2 * fy / h, 2 * (cy + 0.5) / h - 1, 0],
                [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
                [0, 0, -1, 0],
            ]
        )
        return proj.flatten(order="F").tolist()

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> (..., 3) of (u, v, camera_z)."""
        points = np.asarray(points, dtype=np.float64)
        inv = np.linalg.inv(self.pose)
        cam = points @ inv[:3, :3].T + inv[:3, 3]
        z = cam[..., 2]
        u = self.K[0, 0] * cam[..., 0] / z + self.K[0, 2]
        v = self.K[1, 1] * cam[..., 1] / z + self.K[1, 2]
        return np.stack([u, v, z], axis=-1)

    def backproject(self, u, v, z) -> np.ndarray:
        """Pixel coordinates and camera_z depth -> world points (..., 3)."""
        u, v, z = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (u, v, z)))
        x = (u - self.K[0, 2]) * z / self.K[0, 0]
        y = (v - self.K[1, 2]) * z / self.K[1, 1]
        cam = np.stack([x, y, z], axis=-1)
        return cam @ self.pose[:3, :3].T + self.pose[:3, 3]

    def ray_plane_depth(self, u, v, height: float = 0.0) -> np.ndarray:
        """camera_z at which the rays through pixels (u, v) meet the horizontal plane z = height."""
        u, v = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
        ray = np.stack(
            [(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1], np.ones_like(u)], -1
        )
        world_dir = ray @ self.pose[:3, :3].T
        return (height - self.pose[2, 3]) / world_dir[..., 2]

    def plane_xy(self, height: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """World x and y (float32, image-shaped) where every pixel's ray meets the plane z = height."""
        a = ((np.arange(self.width) - self.K[0, 2]) / self.K[0, 0])[None, :]
        b = ((np.arange(self.height) - self.K[1, 2]) / self.K[1, 1])[:, None]
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self.pose[:3, :3]
        eye = self.pose[:3, 3]
        s = (height - eye[2]) / (r20 * a + r21 * b + r22)
        x = eye[0] + s * (r00 * a + r01 * b + r02)
        y = eye[1] + s * (r10 * a + r11 * b + r12)
        return x.astype(np.float32), y.astype(np.float32)

    def render(self, world: World, light: dict | None = None) -> Frame:
        """Render RGB, metric depth and body ids of the world; `light`: getCameraImage's light arguments.

        With shadows on, a tiny render first: the EGL renderer draws shadows from the light of its previous
        shadowed render (measured), so without it an image would depend on the scene rendered before.
        """
        light = LIGHT if light is None else light
        if light.get("shadow"):
            self._draw(world, light, (PRIME_SIZE, PRIME_SIZE))
        _, _, rgba, zbuf, seg = self._draw(world, light, (self.width, self.height))
        shape = self.size
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (*shape, 4))[..., :3].copy()
        zbuf = np.reshape(np.asarray(zbuf, dtype=np.float64), shape)
        depth = self.far * self.near / (self.far - (self.far - self.near) * zbuf)
        seg = np.reshape(np.asarray(seg, dtype=np.int32), shape)
        return Frame(rgb, depth.astype(np.float32), seg)

    def _draw(self, world: World, light: dict, size: tuple[int, int]) -> tuple:
        """getCameraImage of this view at `size` (width, height) pixels."""
        with quiet():
            return world.bc.getCameraImage(
                *size,
                self.view_matrix(),
                self.projection_matrix(world.pixel_shift),
                renderer=world.renderer_flag,
                **light,
            )


@dataclass(frozen=True)
class DepthNoise:
    """Structured-light/ToF-like depth corruption: axial noise growing with depth, and dropout holes.

    sigma(z) = a + b (z - c)^2 (Nguyen et al.'s Kinect model); holes at depth edges, random blobs and
    scattered pixels become NaN.
    """

    sigma: tuple[float, float, float] = (0.0012, 0.0019, 0.4)
    edge_threshold: float = 0.01
    edge_dropout: float = 0.5
    blobs: float = 3.0
    blob_radius: tuple[float, float] = (0.005, 0.02)  # fractions of the image width
    pixel_dropout: float = 0.002

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a, b, c = self.sigma
        depth = np.asarray(depth, dtype=np.float64)
        noisy = depth + rng.normal(size=depth.shape) * (a + b * (depth - c) ** 2)
        holes = self._edge_holes(depth, rng) | self._blob_holes(depth.shape, rng)
        holes |= rng.random(depth.shape) < self.pixel_dropout
        return np.where(holes, np.nan, noisy).astype(np.float32)

    def _edge_holes(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        kernel = np.ones((3, 3), np.uint8)
        d = depth.astype(np.float32)
        edge = (cv2.dilate(d, kernel) - cv2.erode(d, kernel)) > self.edge_threshold
        return edge & (rng.random(depth.shape) < self.edge_dropout)

    def _blob_holes(self, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
        h, w = shape
        mask = np.zeros(shape, np.uint8)
        for _ in range(rng.poisson(self.blobs)):
            centre = (int(rng.integers(w)), int(rng.integers(h)))
            axes = tuple(max(1, int(w * rng.uniform(*self.blob_radius))) for _ in range(2))
            cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        return mask.astype(bool)
