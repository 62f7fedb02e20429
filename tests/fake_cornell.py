"""A factory that writes small fake Cornell folders (PNG, cpos/cneg, d.tiff or a PCD from a known camera)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import tifffile

SIZE = (480, 640)
BOARD = (225, 222, 215)
OBJECT = (40, 60, 150)
# Float corners as Cornell writes them: p0->p1 the opening edge, p1->p2 the jaw edge.
POS = np.array(
    [
        [[253.0, 319.7], [309.0, 324.0], [307.0, 350.0], [251.0, 345.7]],
        [[255.0, 324.877], [308.0, 332.0], [313.0, 295.0], [260.0, 287.877]],
    ]
)
NEG = np.array([[[280.5, 300.25], [281.5, 360.0], [271.5, 360.5], [270.5, 300.75]]])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera in the robot-base frame (millimetres), looking down at the table z = 0."""

    K: np.ndarray
    R: np.ndarray  # world -> camera
    centre: np.ndarray  # mm

    @classmethod
    def looking_at(cls, centre=(550.0, 120.0, 820.0), target=(620.0, -10.0, 0.0)) -> Camera:
        centre, target = np.asarray(centre, float), np.asarray(target, float)
        z = (target - centre) / np.linalg.norm(target - centre)
        x = np.cross(z, [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        k = np.array([[575.0, 0.0, 319.5], [0.0, 578.0, 239.5], [0.0, 0.0, 1.0]])
        return cls(k, np.stack([x, y, z]), centre)

    @property
    def pose(self) -> np.ndarray:
        """Camera-to-world, metres."""
        pose = np.eye(4)
        pose[:3, :3] = self.R.T
        pose[:3, 3] = self.centre / 1000
        return pose

    def points(self, u: np.ndarray, v: np.ndarray, height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (mm) seen at pixels (u, v) on the plane z = height, and their camera z (mm)."""
        rays = (self.R.T @ np.linalg.solve(self.K, np.vstack([u, v, np.ones_like(u)]))).T
        t = (height - self.centre[2]) / rays[:, 2]
        return self.centre + t[:, None] * rays, t


CAMERA = Camera.looking_at()


def object_box(number: int) -> tuple[int, int, int, int]:
    """x0, y0, x1, y1 of the fake object in image `number` (it moves a little from image to image)."""
    dx = (number * 7) % 40
    return 250 + dx, 290, 310 + dx, 355


def board(size: tuple[int, int] = SIZE, seed: int = 0) -> np.ndarray:
    """An RGB picture of the empty scene: a light board on a dark floor, with sensor noise."""
    rng = np.random.default_rng(seed)
    h, w = size
    image = np.full((h, w, 3), (70, 60, 55), np.uint8)
    image[h // 10 : h - h // 12, w // 12 : w - w // 8] = BOARD
    noise = rng.integers(-4, 5, image.shape)
    return np.clip(image.astype(int) + noise, 0, 255).astype(np.uint8)


def scene(number: int, size: tuple[int, int] = SIZE) -> np.ndarray:
    image = board(size, seed=number)
    x0, y0, x1, y1 = object_box(number)
    image[y0:y1, x0:x1] = OBJECT
    return image


def write_png(path: Path, rgb: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


def rect_text(corners: np.ndarray, newline: str = "\n", trailing: str = " ") -> str:
    """Cornell's rectangle file text: 4 lines 'x y' per rectangle, as the dataset writes them."""
    rows = [f"{x:g} {y:g}{trailing}" for x, y in np.asarray(corners).reshape(-1, 2)]
    return "".join(row + newline for row in rows)


def depth_image(number: int, size: tuple[int, int] = SIZE) -> np.ndarray:
    """A float32 range image in metres (table, with the object 5 cm nearer)."""
    depth = np.full(size, 0.8, np.float32)
    x0, y0, x1, y1 = object_box(number)
    depth[y0:y1, x0:x1] = 0.75
    depth += np.linspace(0, 0.05, size[1], dtype=np.float32)
    return depth


def ripple(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Height (mm) of the uneven cloth on the table: real scenes are not one plane, which a DLT needs."""
    return 30.0 * (1 + np.sin(u / 60.0) * np.cos(v / 45.0))


def write_pcd(
    path: Path,
    number: int = 100,
    camera: Camera = CAMERA,
    step: int = 4,
    newline: str = "\n",
    pixel_noise: float = 0.0,
) -> dict[str, np.ndarray]:
    """A PCD v0.7 ascii cloud of every `step`-th pixel of the table scene; returns the ground truth.

    `pixel_noise` (px) moves each point off the ray of the pixel it is indexed to: a camera a DLT fits badly.
    """
    h, w = SIZE
    v, u = (a.ravel().astype(float) for a in np.mgrid[0:h:step, 0:w:step])
    x0, y0, x1, y1 = object_box(number)
    on_object = (u >= x0) & (u < x1) & (v >= y0) & (v < y1)
    jitter = np.random.default_rng(number).normal(0, pixel_noise, (2, len(u))) if pixel_noise else 0
    xyz, z = camera.points(*(np.vstack([u, v]) + jitter), np.where(on_object, 40.0, 0.0) + ripple(u, v))
    index = (v * w + u).astype(np.int64)
    header = [
        "# .PCD v.7 - Point Cloud Data file format",
        "VERSION .7",
        "FIELDS x y z rgb index",
        "SIZE 4 4 4 4 4",
        "TYPE F F F F U",
        "COUNT 1 1 1 1 1",
        f"WIDTH {len(u)}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {len(u)}",
        "DATA ascii",
    ]
    rows = [f"{a:.4f} {b:.4f} {c:.4f} 4.2108e+06 {i}" for (a, b, c), i in zip(xyz, index, strict=True)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(newline.join([*header, *rows]) + newline, newline="")
    return {"xyz": np.round(xyz, 4), "index": index, "z": z}


def write_sample(
    folder: Path,
    number: int = 100,
    *,
    pos: np.ndarray | str | None = POS,
    neg: np.ndarray | str | None = NEG,
    depth: str | None = "tiff",
    newline: str = "\n",
    rgb: np.ndarray | None = None,
    pixel_noise: float = 0.0,
) -> Path:
    """Write pcdNNNN{r.png, cpos.txt, cneg.txt} and depth ('tiff', 'pcd', 'both' or None) into `folder`.

    `pos`/`neg` may be corner arrays, literal file text, or None (file not written).
    """
    stem = folder / f"pcd{number:04d}"
    write_png(Path(f"{stem}r.png"), scene(number) if rgb is None else rgb)
    for suffix, rects in (("cpos", pos), ("cneg", neg)):
        if rects is not None:
            text = rects if isinstance(rects, str) else rect_text(rects, newline)
            Path(f"{stem}{suffix}.txt").write_bytes(text.encode())
    if depth in ("tiff", "both"):
        tifffile.imwrite(f"{stem}d.tiff", depth_image(number))
    if depth in ("pcd", "both"):
        write_pcd(Path(f"{stem}.txt"), number, newline=newline, pixel_noise=pixel_noise)
    return folder


def write_dataset(root: Path, numbers=(100, 101, 102), folder: str | None = "01", **kw) -> Path:
    """A small Cornell tree: root/01/pcdNNNN* (or flat when folder is None)."""
    for n in numbers:
        write_sample(root / folder if folder else root, n, **kw)
    return root
