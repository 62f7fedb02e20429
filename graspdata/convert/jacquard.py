"""Jacquard: <view>_<objectid>_{RGB.png, perfect_depth.tiff, stereo_depth.tiff, mask.png, grasps.txt}.

Depth is stored as `camera_z`: Jacquard is rendered (Blender), and its depth images are the renderer's
z-buffer in metres. On the real samples the table around the object is an exact plane when read as z-depth
(1/z is affine in (u, v) to float precision) and is visibly curved when read as a Euclidean range for any
plausible focal length; see docs/jacquard.md. Stereo depth marks invalid pixels with -1; any value <= 0 or
not finite becomes NaN. The object mask becomes instance 1 and every grasp belongs to it.
"""

from __future__ import annotations

import argparse
import io
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from graspdata.convert.engine import ConvertOptions, Loaded, Target, run
from graspdata.convert.images import decode_grey, decode_rgb, read_tiff
from graspdata.errors import GraspDataError, SampleError
from graspdata.geometry import normalize_angle
from graspdata.output import Report
from graspdata.sample import Grasps, Sample

KIND = "jacquard"
DEPTHS = ("perfect", "stereo")
SUFFIXES = {
    "rgb": "_RGB.png",
    "perfect": "_perfect_depth.tiff",
    "stereo": "_stereo_depth.tiff",
    "mask": "_mask.png",
    "grasps": "_grasps.txt",
}
FIELDS = ("x", "y", "theta", "opening", "jaw")


@dataclass(frozen=True)
class Task:
    """One sample: the common prefix of its files ('<dir>/<view>_<objectid>') and the depth to read."""

    stem: str
    depth: str

    def path(self, part: str) -> Path:
        return Path(self.stem + SUFFIXES[part])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--depth", choices=DEPTHS, default="perfect", help="which depth image to store (default: perfect)"
    )


def find_stems(src: Path) -> list[str]:
    """Every '<dir>/<view>_<objectid>' prefix that has any Jacquard file below src, sorted (hidden files not)."""
    stems = set()
    for folder, _, files in os.walk(src):
        for name in files:
            if name.startswith("."):
                continue
            for suffix in SUFFIXES.values():
                if name.endswith(suffix) and len(name) > len(suffix):
                    stems.add(os.path.join(folder, name[: -len(suffix)]))
    return sorted(stems)


def convert(src: str | Path, out: str | Path, options: ConvertOptions, depth: str = "perfect") -> Report:
    """Convert a Jacquard folder (object folders, or the files directly) into one unified file."""
    src = Path(src)
    if depth not in DEPTHS:
        raise GraspDataError(f"--depth must be one of {', '.join(DEPTHS)}, not {depth!r}")
    if not src.is_dir():
        raise GraspDataError("no such source folder", src)
    stems = find_stems(src)
    if not stems:
        raise GraspDataError("no Jacquard samples (*_RGB.png) found", src)
    target = Target(
        depth_kind="camera_z",
        sources=[{"kind": KIND, "root": str(src.resolve()), "options": {"depth": depth}}],
        instance_mask_method="dataset-mask",
    )
    tasks = [Task(stem, depth) for stem in stems]
    return run(tasks, load, out, target, options, desc=KIND)


def load(task: Task) -> Loaded:
    """Read one sample; a missing, corrupt or mis-sized file raises SampleError (the sample is skipped)."""
    rgb_path = task.path("rgb")
    name = rgb_path.name[: -len(SUFFIXES["rgb"])]
    view, sep, object_id = name.partition("_")
    if not sep or not view or not object_id:
        raise SampleError("name is not <view>_<objectid>_RGB.png", rgb_path)
    rgb = _read_png(rgb_path, decode_rgb)
    size = rgb.shape[:2]
    depth = _check_size(read_depth(task.path(task.depth)), size, task.path(task.depth))
    mask = _check_size(_read_png(task.path("mask"), decode_grey), size, task.path("mask"))
    grasps, warnings = read_grasps(task.path("grasps"))
    sample = Sample(
        id=f"{KIND}/{name}",
        rgb=rgb,
        depth=depth,
        grasps=grasps,
        object_id=object_id,
        source=str(Path(rgb_path).resolve()),
        instance_mask=(mask > 0).astype(np.uint16),
    )
    return Loaded(sample, warnings)


def _require(path: Path) -> None:
    if not path.is_file():
        raise SampleError("missing file; sample skipped", path)


def _read_png(path: Path, decode: Callable[[bytes], np.ndarray | None]) -> np.ndarray:
    _require(path)
    image = decode(path.read_bytes())
    if image is None:
        raise SampleError("corrupt or truncated PNG; sample skipped", path)
    return image


def read_depth(path: Path) -> np.ndarray:
    """A Jacquard depth TIFF as float32 metres; values <= 0 (stereo's -1) or not finite become NaN."""
    _require(path)
    try:
        depth = read_tiff(path)
    except Exception as exc:
        raise SampleError(f"corrupt or truncated TIFF ({exc}); sample skipped", path) from None
    if depth.ndim != 2 or depth.dtype.kind not in "fiu":
        raise SampleError(f"depth TIFF is {depth.dtype} {depth.shape}, expected one float channel", path)
    depth = depth.astype(np.float32, copy=False)
    usable = depth > 0  # False for NaN too
    usable &= depth < np.inf
    if not usable.all():
        depth[~usable] = np.nan
    return depth


def _check_size(image: np.ndarray, size: tuple[int, int], path: Path) -> np.ndarray:
    if image.shape[:2] != size:
        raise SampleError(f"image is {image.shape[:2]}, the RGB is {size}; sample skipped", path)
    return image


def read_grasps(path: Path) -> tuple[Grasps, list[str]]:
    """All rows `x;y;theta;opening;jaw` of a grasps file (pixels, degrees) and a warning per bad row.

    Blank lines are ignored. theta is converted to our convention (counter-clockwise on screen):
    theta_ours = -theta_jacquard, in radians, reduced to [0, pi).
    """
    _require(path)
    try:
        text = path.read_text(encoding="utf-8")  # universal newlines: CRLF and LF alike
    except (OSError, UnicodeDecodeError) as exc:
        raise SampleError(f"unreadable grasps file ({exc}); sample skipped", path) from None
    if not text.strip():
        raise SampleError("empty grasps file; sample skipped", path)
    values = _parse_clean(text)
    if values is not None:
        return to_grasps(values), []
    values, problems = _parse_rows(pd.Series(text.splitlines(), dtype=object))
    warnings = [f"{path}:{i + 1}: {problem}; row skipped" for i, problem in sorted(problems.items())]
    if len(values) == 0:
        first = min(problems)
        raise SampleError(f"no valid grasp row (first: {problems[first]}); sample skipped", path, first + 1)
    return to_grasps(values), warnings


def _parse_clean(text: str) -> np.ndarray | None:
    """The (M, 5) rows when every row is good (numpy's C parser, the common case), else None."""
    try:
        values = np.loadtxt(io.StringIO(text), delimiter=";", comments=None, ndmin=2, dtype=np.float64)
    except ValueError:
        return None
    good = values.shape[1] == len(FIELDS) and np.isfinite(values).all() and (values[:, 3:] > 0).all()
    return values if good else None


def _parse_rows(lines: pd.Series) -> tuple[np.ndarray, dict[int, str]]:
    """Good rows as an (M, 5) array, and {line index: problem} for the others (vectorised, no line loop)."""
    lines = lines[lines.str.strip() != ""]
    fields = lines.str.split(";")
    counts = fields.str.len()
    problems = {
        i: f"{n} fields, expected {len(FIELDS)} ({';'.join(FIELDS)})"
        for i, n in counts[counts != len(FIELDS)].items()
    }
    rows = fields[counts == len(FIELDS)]
    table = pd.DataFrame(rows.tolist(), index=rows.index, columns=list(FIELDS), dtype=object)
    values = table.apply(pd.to_numeric, errors="coerce").to_numpy(np.float64).reshape(-1, len(FIELDS))
    numeric = np.isfinite(values).all(axis=1)
    sized = numeric & (values[:, 3] > 0) & (values[:, 4] > 0)
    bad_field = np.argmin(np.isfinite(values), axis=1)
    problems.update(
        {
            i: f"non-numeric {FIELDS[j]}"
            for i, j in zip(table.index[~numeric], bad_field[~numeric], strict=True)
        }
    )
    problems.update(dict.fromkeys(table.index[numeric & ~sized], "opening and jaw must be > 0"))
    return values[sized], problems


def to_grasps(rows: np.ndarray) -> Grasps:
    """(M, 5) Jacquard rows (x, y, theta deg, opening, jaw) -> positive grasps of instance 1, score 1."""
    params = rows.astype(np.float64).copy()
    params[:, 2] = normalize_angle(-np.deg2rad(rows[:, 2]))
    m = len(params)
    return Grasps.from_params(params, np.ones(m, bool), np.ones(m, np.int32), np.ones(m, np.float32))
