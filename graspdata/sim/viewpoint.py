"""Random camera views of the table: height, tilt, yaw, field of view and principal point, drawn per scene.

A view looks at a point near the table centre from `height` above the table, its optical axis `tilt` from
straight down toward `azimuth`, turned by `yaw` about that axis. Draws that would not see a disc of
`view_radius` around the centre (where the objects are) are drawn again, so the objects stay in view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspdata.sim.camera import Camera, CameraConfig, intrinsics, look_at

MAX_DRAWS = 100
OBJECT_TOP = 0.1  # m: the disc is checked at the table and this high above it


@dataclass(frozen=True)
class ViewConfig:
    """The ranges views are drawn from (uniform in each)."""

    height: tuple[float, float] = (0.5, 1.5)  # m above the table
    max_tilt_deg: float = 15.0  # from straight down, any azimuth
    hfov_deg: tuple[float, float] = (45.0, 75.0)  # horizontal field of view
    principal_px: float = 4.0  # max principal-point offset per axis
    aim_m: float = 0.03  # max distance of the looked-at point from the table centre
    view_radius: float = 0.2  # m of table around the centre every view sees (at the table and OBJECT_TOP)
    far: float = 5.0  # m, far clipping plane (the floor below the table stays in range)
    near_share: float = 0.4  # near clipping plane at this share of the lowest height (EGL's depth buffer
    # has 16 bits: its steps grow as z^2 / near, 0.07 mm at 1 m for a 0.2 m near plane)


@dataclass(frozen=True)
class View:
    """One drawn view (angles in degrees, lengths in metres, offsets in pixels)."""

    height: float
    tilt: float
    azimuth: float
    yaw: float
    hfov: float
    principal: tuple[float, float]
    target: tuple[float, float]

    def camera(self, base: CameraConfig, config: ViewConfig) -> Camera:
        """The camera of this view with the image size of `base`."""
        tilt, azimuth, yaw = np.deg2rad([self.tilt, self.azimuth, self.yaw])
        target = np.array([*self.target, 0.0])
        eye = target + self.height * np.array(
            [np.tan(tilt) * np.cos(azimuth), np.tan(tilt) * np.sin(azimuth), 1]
        )
        K = intrinsics(base.width, base.height, self.hfov)
        K[:2, 2] += self.principal
        up = (-np.sin(yaw), np.cos(yaw), 0.0)
        near = config.near_share * config.height[0]
        return Camera(K, look_at(eye, target, up), base.width, base.height, near, config.far)

    def record(self) -> dict:
        return {
            "height": round(self.height, 4),
            "tilt": round(self.tilt, 3),
            "azimuth": round(self.azimuth, 3),
            "yaw": round(self.yaw, 3),
            "hfov": round(self.hfov, 3),
            "principal": np.round(self.principal, 3).tolist(),
            "target": np.round(self.target, 4).tolist(),
        }


def _draw(rng: np.random.Generator, config: ViewConfig) -> View:
    radius, angle = config.aim_m * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
    return View(
        height=float(rng.uniform(*config.height)),
        tilt=float(rng.uniform(0, config.max_tilt_deg)),
        azimuth=float(rng.uniform(0, 360)),
        yaw=float(rng.uniform(0, 360)),
        hfov=float(rng.uniform(*config.hfov_deg)),
        principal=tuple(float(p) for p in rng.uniform(-config.principal_px, config.principal_px, 2)),
        target=(float(radius * np.cos(angle)), float(radius * np.sin(angle))),
    )


def sees_disc(camera: Camera, radius: float) -> bool:
    """Whether the camera sees the disc of `radius` about the table centre, at the table and OBJECT_TOP."""
    angles = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros_like(angles)], -1)
    points = np.concatenate([ring, ring + np.array([0.0, 0.0, OBJECT_TOP])])
    u, v, z = camera.project(points).T
    return bool(
        (z > 0).all()
        and (u >= 0).all()
        and (u <= camera.width - 1).all()
        and (v >= 0).all()
        and (v <= camera.height - 1).all()
    )


def draw_view(rng: np.random.Generator, base: CameraConfig, config: ViewConfig) -> tuple[View, Camera]:
    """A random view whose camera sees the objects' disc (redrawn until it does)."""
    for _ in range(MAX_DRAWS):
        view = _draw(rng, config)
        camera = view.camera(base, config)
        if sees_disc(camera, config.view_radius):
            return view, camera
    raise ValueError(
        f"no camera drawn from these ranges sees {config.view_radius} m around the table centre in {MAX_DRAWS} "
        "tries: allow higher or wider views"
    )
