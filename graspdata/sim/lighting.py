"""Random lighting for a scene: the renderer's light, then image-level colour, exposure and sensor noise.

The renderer gets the light direction (within a cone about the vertical; cast shadows on) and PyBullet's
ambient, diffuse and specular coefficients. Measured here: the tiny renderer uses all of them, the EGL
renderer only the direction (and draws shadows either way). Light colour and intensity are therefore applied
to the image, as a per-channel gain, with the rest of the image-level jitter: gamma, contrast, brightness, a
smooth brightness gradient across the image, saturation and Gaussian sensor noise.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class LightingConfig:
    """Ranges the lighting is drawn from (uniform in each)."""

    cone_deg: float = 35.0  # light direction within this angle of the vertical
    ambient: tuple[float, float] = (0.3, 0.7)  # renderer coefficients (tiny renderer only)
    diffuse: tuple[float, float] = (0.3, 0.8)
    specular: tuple[float, float] = (0.0, 0.4)
    intensity: tuple[float, float] = (0.75, 1.25)  # image gain
    tint: float = 0.12  # max per-channel deviation of the light colour from white
    gradient: float = 0.25  # max brightness fall-off across the image
    gamma: tuple[float, float] = (0.8, 1.25)
    contrast: tuple[float, float] = (0.8, 1.2)
    brightness: float = 12.0  # max offset, 8-bit levels
    saturation: tuple[float, float] = (0.7, 1.3)
    noise: tuple[float, float] = (0.0, 4.0)  # std of the sensor noise, 8-bit levels


@dataclass(frozen=True)
class Light:
    """One scene's drawn lighting."""

    direction: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float
    colour: tuple[float, float, float]  # per-channel gain (intensity included)
    gradient: float
    gradient_angle: float  # rad, direction of the fall-off in the image
    gamma: float
    contrast: float
    brightness: float
    saturation: float
    noise: float

    def renderer_args(self) -> dict:
        """getCameraImage's light arguments."""
        return {
            "lightDirection": list(self.direction),
            "lightAmbientCoeff": self.ambient,
            "lightDiffuseCoeff": self.diffuse,
            "lightSpecularCoeff": self.specular,
            "shadow": 1,
        }

    def apply(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The image-level part: colour gain, gamma, contrast and brightness (one lookup table per channel),
        then the brightness gradient, saturation and sensor noise."""
        levels = np.arange(256, dtype=np.float64)[:, None] / 255
        tone = np.clip(levels * np.asarray(self.colour), 0, 1) ** self.gamma
        tone = (tone - 0.5) * self.contrast + 0.5 + self.brightness / 255
        x = cv2.LUT(rgb, (tone * 255).astype(np.float32).reshape(256, 1, 3))
        h, w = rgb.shape[:2]
        u = (np.arange(w, dtype=np.float32) / w - 0.5) * np.cos(self.gradient_angle)
        v = (np.arange(h, dtype=np.float32) / h - 0.5) * np.sin(self.gradient_angle)
        x *= (1 - self.gradient * (u[None, :] + v[:, None] + 0.5))[..., None]
        grey = x.mean(axis=2, keepdims=True)
        x = grey + np.float32(self.saturation) * (x - grey)
        x += rng.standard_normal(x.shape, dtype=np.float32) * np.float32(self.noise)
        return np.clip(x + 0.5, 0, 255).astype(np.uint8)

    def record(self) -> dict:
        return {k: np.round(v, 4).tolist() for k, v in asdict(self).items()}


def draw_light(rng: np.random.Generator, config: LightingConfig) -> Light:
    """Random lighting; directions are uniform over the cone's solid angle."""
    cos = rng.uniform(np.cos(np.deg2rad(config.cone_deg)), 1.0)
    sin, phi = np.sqrt(1 - cos**2), rng.uniform(0, 2 * np.pi)
    colour = rng.uniform(config.intensity[0], config.intensity[1]) * (
        1 + rng.uniform(-config.tint, config.tint, 3)
    )
    return Light(
        direction=(float(sin * np.cos(phi)), float(sin * np.sin(phi)), float(cos)),
        ambient=float(rng.uniform(*config.ambient)),
        diffuse=float(rng.uniform(*config.diffuse)),
        specular=float(rng.uniform(*config.specular)),
        colour=tuple(float(c) for c in colour),
        gradient=float(rng.uniform(0, config.gradient)),
        gradient_angle=float(rng.uniform(0, 2 * np.pi)),
        gamma=float(rng.uniform(*config.gamma)),
        contrast=float(rng.uniform(*config.contrast)),
        brightness=float(rng.uniform(-config.brightness, config.brightness)),
        saturation=float(rng.uniform(*config.saturation)),
        noise=float(rng.uniform(*config.noise)),
    )
