"""Procedural textures (noise, wood, checker, paper; plain has none) and surfaces that colour them.

Textures are tileable grey-level images in [0, 1], made from a fixed seed per (kind, variant) and cached per
process, so every worker paints the same pattern. A `Surface` maps surface coordinates in metres onto a
texture (tile size, rotation, offset) and the texture's grey level onto a blend of two colours.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

KINDS = ("plain", "noise", "wood", "checker", "paper")
VARIANTS = 6  # cached patterns per kind
SIZE = 512  # texture side, pixels
REMAP_COLS = 1024  # samples are laid out in rows of this many (remap takes images under 32767 a side)


def _normalise(image: np.ndarray) -> np.ndarray:
    """Stretch to [0, 1] between the 1st and 99th percentiles (clipped), as float32."""
    lo, hi = np.percentile(image, [1, 99])
    return np.clip((image - lo) / max(hi - lo, 1e-9), 0, 1).astype(np.float32)


def spectral_noise(rng: np.random.Generator, beta: float, stretch: float = 1.0) -> np.ndarray:
    """Tileable noise with a 1/f^beta amplitude spectrum; `stretch` > 1 elongates it along the rows."""
    fy = np.fft.fftfreq(SIZE)[:, None]
    fx = np.fft.fftfreq(SIZE)[None, :] * stretch
    f = np.hypot(fx, fy)
    f[0, 0] = np.inf
    spectrum = (rng.normal(size=f.shape) + 1j * rng.normal(size=f.shape)) / f**beta
    return _normalise(np.fft.ifft2(spectrum).real)


def _wood(rng: np.random.Generator) -> np.ndarray:
    """Grain: rings along the rows, warped by smooth noise, with fine streaks."""
    rows = np.arange(SIZE)[:, None] / SIZE
    warp = spectral_noise(rng, 2.5) - 0.5
    rings = int(rng.integers(6, 20))
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (rings * rows + rng.uniform(0.5, 1.5) * warp))
    streaks = spectral_noise(rng, 1.2, stretch=8.0)
    return _normalise(grain**2 * 0.65 + streaks * 0.35)


def _checker(rng: np.random.Generator) -> np.ndarray:
    squares = int(rng.choice([4, 6, 8, 12, 16]))
    index = np.arange(SIZE) * squares // SIZE
    return ((index[:, None] + index[None, :]) % 2).astype(np.float32)


def _paper(rng: np.random.Generator) -> np.ndarray:
    """Fine fibres over faint blotches."""
    return _normalise(0.7 * spectral_noise(rng, 0.6) + 0.3 * spectral_noise(rng, 2.0))


@functools.cache
def texture(kind: str, variant: int) -> np.ndarray:
    """The cached (SIZE, SIZE) float32 pattern of a kind (not plain) and variant."""
    rng = np.random.default_rng([KINDS.index(kind), variant])
    if kind == "noise":
        return spectral_noise(rng, rng.uniform(0.8, 2.2))
    makers = {"wood": _wood, "checker": _checker, "paper": _paper}
    if kind not in makers:
        raise ValueError(f"texture kind must be one of {KINDS[1:]}, not {kind!r}")
    return makers[kind](rng)


def sample(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear, wrapped samples of `image` at float texel coordinates x, y (any shape, the same)."""
    h, w = image.shape
    n = x.size
    rows = max(1, -(-n // REMAP_COLS))
    maps = np.zeros((2, rows * REMAP_COLS), np.float32)
    maps[0, :n] = np.mod(x, w).ravel()  # remap's fixed point needs small coordinates
    maps[1, :n] = np.mod(y, h).ravel()
    maps = maps.reshape(2, rows, REMAP_COLS)
    out = cv2.remap(image, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1)[:n].reshape(x.shape)


@dataclass(frozen=True)
class Surface:
    """A look: `kind`/`variant` texture blending `colours` (RGB in [0, 1]), one tile per `tile` metres."""

    kind: str
    colours: tuple[tuple[float, float, float], tuple[float, float, float]]
    variant: int = 0
    tile: float = 0.2
    angle: float = 0.0  # rad, rotation of the texture on the surface
    offset: tuple[float, float] = (0.0, 0.0)  # m

    @property
    def reference(self) -> np.ndarray:
        """The colour the renderer is given (the blend's middle); painting scales pixels by colour/reference."""
        c0, c1 = (np.asarray(c, np.float64) for c in self.colours)
        return c0 if self.kind == "plain" else (c0 + c1) / 2

    def colour(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """RGB (..., 3) float32 at surface coordinates x, y in metres (arrays of one shape)."""
        c0, c1 = (np.asarray(c, np.float32) for c in self.colours)
        if self.kind == "plain":
            return np.broadcast_to(c0, (*np.shape(x), 3))
        cos, sin = np.cos(self.angle), np.sin(self.angle)
        x, y = x + self.offset[0], y + self.offset[1]
        scale = SIZE / self.tile
        t = sample(texture(self.kind, self.variant), (x * cos + y * sin) * scale, (y * cos - x * sin) * scale)
        return c0 + (c1 - c0) * t[..., None]

    def record(self) -> dict:
        """JSON-ready description (rounded)."""
        return {
            "kind": self.kind,
            "variant": self.variant,
            "colours": np.round(self.colours, 4).tolist(),
            "tile": round(self.tile, 4),
            "angle": round(self.angle, 4),
            "offset": np.round(self.offset, 4).tolist(),
        }
