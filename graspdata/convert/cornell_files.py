"""Readers for the files of the Cornell grasp dataset: images, depth tiffs, rectangles, z.txt, background map.

Bad sample files raise SampleError (the sample is skipped); a bad rectangle is dropped with a warning naming
file and line; a bad option file (z.txt) is fatal.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from graspdata.convert.images import decode_rgb, read_tiff
from graspdata.errors import GraspDataError, SampleError

SIZE = (480, 640)
_PNG_END = b"IEND\xaeB`\x82"
_NUMBER = re.compile(r"(?:pcd)?(\d+)", re.IGNORECASE)


def lines(path: Path) -> list[tuple[int, str]]:
    """(line number, stripped text) of the non-blank lines; LF or CRLF, trailing spaces, a BOM tolerated."""
    try:
        text = path.read_bytes().decode("utf-8", errors="replace").lstrip("\ufeff")
    except OSError as exc:
        raise SampleError(f"cannot read ({exc.strerror})", path) from None
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1) if line.strip()]


def read_rgb(path: Path, size: tuple[int, int] = SIZE) -> np.ndarray:
    """An (H, W, 3) uint8 RGB image of exactly `size`."""
    if not path.exists():
        raise SampleError("missing RGB image", path)
    data = path.read_bytes()
    if path.suffix.lower() == ".png" and _PNG_END not in data[-16:]:
        raise SampleError("truncated PNG (no IEND chunk)", path)
    image = decode_rgb(data)
    if image is None:
        raise SampleError("cannot decode image (corrupt)", path)
    check_size(image, size, path)
    return image


def read_depth_tiff(path: Path, size: tuple[int, int] = SIZE) -> np.ndarray:
    """A float32 depth tiff in metres; non-finite and non-positive values become NaN."""
    try:
        depth = read_tiff(path)
    except Exception as exc:  # tifffile raises many kinds on a damaged file; all mean "unreadable"
        raise SampleError(f"cannot decode depth tiff ({type(exc).__name__}: {exc})", path) from None
    if depth.ndim != 2:
        raise SampleError(f"depth tiff has shape {depth.shape}, expected a single channel", path)
    check_size(depth, size, path)
    depth = depth.astype(np.float32, copy=False)
    depth[~(depth > 0)] = np.nan
    return depth


def check_size(image: np.ndarray, size: tuple[int, int], path: Path) -> None:
    if image.shape[:2] != tuple(size):
        h, w = image.shape[:2]
        raise SampleError(f"image is {h}x{w}, expected {size[0]}x{size[1]}", path)


def read_rectangles(path: Path) -> tuple[np.ndarray, list[str]]:
    """(M, 4, 2) float64 corners of a cpos/cneg file (4 lines "x y" per rectangle) and the warnings.

    A rectangle with a NaN corner or a non-numeric line is dropped with a warning; a file whose line count
    is not a multiple of 4 cannot be grouped safely and raises SampleError.
    """
    rows = lines(path)
    if len(rows) % 4:
        raise SampleError(f"{len(rows)} coordinate lines, not a multiple of 4", path)
    kept, warnings = [], []
    for start in range(0, len(rows), 4):
        group = rows[start : start + 4]
        try:
            corners = np.array([_xy(path, n, text) for n, text in group])
        except SampleError as exc:
            warnings.append(f"{exc}; rectangle dropped")
            continue
        bad = ~np.isfinite(corners).all(axis=1)
        if bad.any():
            warnings.append(f"{path}:{group[int(np.argmax(bad))][0]}: rectangle with NaN corner dropped")
            continue
        kept.append(corners)
    return np.array(kept, np.float64).reshape(-1, 4, 2), warnings


def _xy(path: Path, n: int, text: str) -> tuple[float, float]:
    words = text.split()
    try:
        if len(words) == 2:
            return float(words[0]), float(words[1])
    except ValueError:
        pass
    raise SampleError(f"expected two numbers 'x y', got {text[:40]!r}", path, n)


def image_number(name: str) -> str | None:
    """'0100' for pcd0100, pcd0100r.png, 100 or 0100; None for anything else."""
    match = _NUMBER.fullmatch(Path(name).name.lower().removesuffix(".png").removesuffix("r"))
    return f"{int(match[1]):04d}" if match else None


def read_z_txt(path: Path) -> dict[str, str]:
    """Image number -> object id from the processed release's z.txt (columns: number, object id, ...)."""
    if not path.is_file():
        raise GraspDataError("no such file (--z-txt)", path)
    ids = {}
    for n, text in lines(path):
        words = text.split()
        number = image_number(words[0])
        if len(words) < 2 or number is None:
            raise GraspDataError("expected 'IMAGE_NUMBER OBJECT_ID ...'", path, n)
        ids[number] = words[1]
    return ids


def plate_key(name: str) -> str:
    """A background plate's name without folder, extension, 'r' suffix or underscore: pcdb_0002r.png -> pcdb0002."""
    return Path(name).name.lower().removesuffix(".png").removesuffix("r").replace("_", "")


def read_background_mapping(path: Path, plates: Path) -> tuple[dict[str, Path], list[str]]:
    """Image number -> background plate path (which may not exist), and warnings about unusable lines."""
    found = {plate_key(p.name): p for p in sorted(plates.glob("*.png"))}
    mapping, warnings = {}, []
    for n, text in lines(path):
        words = text.split()
        number = image_number(words[0])
        if len(words) < 2 or number is None:
            warnings.append(f"{path}:{n}: expected 'IMAGE BACKGROUND', got {text[:40]!r}; line ignored")
            continue
        key = plate_key(words[1])
        mapping[number] = found.get(key, plates / f"{key}r.png")
    return mapping, warnings
