"""Fast reader for ASCII PCD v0.7 point clouds (the Cornell pcdNNNN.txt files) and depth images made from them.

The header is read line by line; the data section is parsed in one vectorised pass by pandas' C parser,
with the column types the header declares. A single-space tokeniser is tried first (PCL writes single
spaces); any sign of irregular spacing (an empty field reads as NaN) re-parses with the whitespace tokeniser.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from graspdata.convert.dlt import CameraFit, fit_camera
from graspdata.errors import SampleError

MM = 1e-3


@dataclass
class PointCloud:
    """The points of a PCD file: one column per field, typed as the header says (F4 -> float32, I/U -> int64)."""

    path: Path
    columns: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))

    def column(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise SampleError(f"point cloud has no field {name!r}", self.path) from None

    def xyz(self) -> np.ndarray:
        """(N, 3) float64 coordinates as stored (Cornell: millimetres, robot-base frame)."""
        return np.column_stack([self.column(c) for c in "xyz"]).astype(np.float64)


def read_header(path: Path) -> tuple[dict[str, list[str]], int]:
    """The header keywords (FIELDS, POINTS, DATA, ...) and the number of header lines before the data."""
    header: dict[str, list[str]] = {}
    with open(path, encoding="ascii", errors="replace") as f:
        for n, line in enumerate(f, 1):
            words = line.split()
            if not words or words[0].startswith("#"):
                continue
            header[words[0].upper()] = words[1:]
            if words[0].upper() == "DATA":
                return header, n
    raise SampleError("not a PCD file (no DATA line)", path)


def _dtypes(header: dict[str, list[str]], fields: tuple[str, ...]) -> dict[str, type]:
    types = header.get("TYPE", ["F"] * len(fields))
    sizes = header.get("SIZE", ["8"] * len(fields))
    if len(types) != len(fields) or len(sizes) != len(fields):
        return dict.fromkeys(fields, np.float64)
    return {
        name: (np.float32 if size == "4" else np.float64) if kind.upper() == "F" else np.int64
        for name, kind, size in zip(fields, types, sizes, strict=True)
    }


def _parse(path: Path, skip: int, dtypes: dict[str, type], sep: str) -> dict[str, np.ndarray] | None:
    """The columns, or None when the text does not parse cleanly with this separator."""
    try:
        frame = pd.read_csv(
            path, sep=sep, header=None, names=list(dtypes), skiprows=skip, dtype=dtypes, engine="c"
        )
    except (ValueError, pd.errors.ParserError):
        return None
    columns = {name: frame[name].to_numpy() for name in dtypes}
    if sep == " " and any(np.isnan(c).any() for c in columns.values() if c.dtype.kind == "f"):
        return None
    return columns


def read_pcd(path: str | Path) -> PointCloud:
    """Read an ASCII PCD file; a malformed or truncated file raises SampleError naming file and line."""
    path = Path(path)
    try:
        header, skip = read_header(path)
    except OSError as exc:
        raise SampleError(f"cannot read point cloud ({exc.strerror})", path) from None
    if header["DATA"] != ["ascii"]:
        raise SampleError(f"unsupported PCD encoding DATA {' '.join(header['DATA'])} (only ascii)", path)
    fields = tuple(header.get("FIELDS", []))
    if not fields or any(c != "1" for c in header.get("COUNT", ["1"] * len(fields))):
        raise SampleError("PCD FIELDS missing or with COUNT other than 1", path)
    dtypes = _dtypes(header, fields)
    columns = _parse(path, skip, dtypes, " ") or _parse(path, skip, dtypes, r"\s+")
    last = None if columns is None else columns[fields[-1]]
    if last is None or (last.dtype.kind == "f" and np.isnan(last).any()):
        raise SampleError(_first_bad_line(path, skip, len(fields)), path)
    points = int(header.get("POINTS", [len(last)])[0])
    if len(last) != points:
        raise SampleError(f"truncated point cloud: {len(last)} points, header says {points}", path)
    return PointCloud(path, columns)


def _first_bad_line(path: Path, skip: int, width: int) -> str:
    """Describe the first data line that is not `width` numbers (only called once parsing has failed)."""
    with open(path, encoding="ascii", errors="replace") as f:
        rows = [(n, line.split()) for n, line in enumerate(f, 1) if n > skip and line.strip()]
    for k, (n, words) in enumerate(rows):
        try:
            [float(w) for w in words]
        except ValueError:
            return f"line {n}: not a number in {' '.join(words)[:40]!r}"
        if len(words) != width:
            if k == len(rows) - 1:
                return f"truncated point cloud: last line {n} has {len(words)} of {width} values"
            return f"line {n}: {len(words)} values, expected {width}"
    return "malformed point data"


def pixel_index(
    cloud: PointCloud, size: tuple[int, int], finite: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel index (row * W + col) of each point with finite coordinates, and which points those are.

    `finite` is the mask of usable points when the caller has it already.
    """
    index = cloud.column("index")
    keep = np.isfinite(cloud.xyz()).all(axis=1) if finite is None else finite
    bad = (index < 0) | (index >= size[0] * size[1])
    if index.dtype.kind == "f":
        bad |= index != np.floor(index)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise SampleError(
            f"point {first} has pixel index {index[first]:g}, outside a {size[0]}x{size[1]} image", cloud.path
        )
    return index[keep].astype(np.int64), keep


def scatter(values: np.ndarray, index: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A float32 image with `values` at flat pixel `index`, NaN elsewhere (a later point wins a pixel)."""
    image = np.full(size[0] * size[1], np.nan, np.float32)
    image[index] = values
    return image.reshape(size)


def range_image(cloud: PointCloud, size: tuple[int, int] = (480, 640)) -> np.ndarray:
    """GG-CNN's Cornell depth: Euclidean distance of each point from the origin, in metres, NaN where none."""
    x, y, z = (cloud.column(c) for c in "xyz")
    distance = np.sqrt(x * x + y * y + z * z) * np.asarray(MM, x.dtype)
    index, keep = pixel_index(cloud, size, finite=np.isfinite(distance))
    return scatter(distance[keep], index, size)


def camera_z_image(cloud: PointCloud, size: tuple[int, int] = (480, 640)) -> tuple[np.ndarray, CameraFit]:
    """Optical-axis depth (metres, NaN where none) after fitting the camera to the points and their pixels."""
    index, keep = pixel_index(cloud, size)
    points = cloud.xyz()[keep] * MM
    pixels = np.column_stack([index % size[1], index // size[1]]).astype(np.float64)
    fit = fit_camera(points, pixels)
    return scatter(fit.depth(points), index, size), fit
