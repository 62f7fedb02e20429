"""Fast reader for ASCII PCD v0.7 point clouds (the Cornell pcdNNNN.txt files) and depth images made from them.

The header is read line by line; the data section is parsed in one vectorised pass by pandas' C parser.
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
    """The points of a PCD file: one float64 column per field."""

    path: Path
    fields: tuple[str, ...]
    data: np.ndarray  # (N, len(fields)) float64

    def __len__(self) -> int:
        return len(self.data)

    def column(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.fields.index(name)]
        except ValueError:
            raise SampleError(f"point cloud has no field {name!r}", self.path) from None

    def xyz(self) -> np.ndarray:
        """(N, 3) coordinates as stored (Cornell: millimetres, robot-base frame)."""
        return np.column_stack([self.column("x"), self.column("y"), self.column("z")])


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
    try:
        frame = pd.read_csv(
            path, sep=r"\s+", header=None, names=fields, skiprows=skip, dtype=np.float64, engine="c"
        )
    except (ValueError, pd.errors.ParserError):
        raise SampleError(_first_bad_line(path, skip, len(fields)), path) from None
    data = frame.to_numpy()
    if np.isnan(data[:, -1]).any():
        raise SampleError(_first_bad_line(path, skip, len(fields)), path)
    points = int(header.get("POINTS", [len(data)])[0])
    if len(data) != points:
        raise SampleError(f"truncated point cloud: {len(data)} points, header says {points}", path)
    return PointCloud(path, fields, data)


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


def pixel_index(cloud: PointCloud, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel index (row * W + col) of each point with finite coordinates, and which points those are."""
    index = cloud.column("index")
    keep = np.isfinite(cloud.xyz()).all(axis=1)
    bad = (index < 0) | (index >= size[0] * size[1]) | (index != np.floor(index))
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
    index, keep = pixel_index(cloud, size)
    return scatter(np.linalg.norm(cloud.xyz()[keep], axis=1) * MM, index, size)


def camera_z_image(cloud: PointCloud, size: tuple[int, int] = (480, 640)) -> tuple[np.ndarray, CameraFit]:
    """Optical-axis depth (metres, NaN where none) after fitting the camera to the points and their pixels."""
    index, keep = pixel_index(cloud, size)
    points = cloud.xyz()[keep] * MM
    pixels = np.column_stack([index % size[1], index // size[1]]).astype(np.float64)
    fit = fit_camera(points, pixels)
    return scatter(fit.depth(points), index, size), fit
