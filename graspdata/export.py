"""Write a unified file back out in a dataset's own layout (`graspdata export FILE --to cornell DIR`).

Cornell layout (flat): pcdNNNNr.png, pcdNNNNcpos.txt / cneg.txt (4 lines "x y" per rectangle, the stored
float corners), pcdNNNNd.tiff (float32 metres) and, when object ids are known, z.txt ("NNNN OBJECT_ID").
The folder is written under a temporary name and renamed into place when complete.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import tifffile
from tqdm import tqdm

from graspdata.atomic import temporary_path
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile

FORMATS = ("cornell",)
FIRST_NUMBER = 100
CORNELL_SIZE = (480, 640)
_CORNELL_ID = re.compile(r"cornell/pcd(\d+)")


def cornell_numbers(ids: list[str]) -> list[int]:
    """The image number of each sample: its own for 'cornell/pcdNNNN' ids, else the next free from 0100."""
    own: dict[int, int] = {}
    used: set[int] = set()
    for k, sample_id in enumerate(ids):
        match = _CORNELL_ID.fullmatch(sample_id)
        if match and int(match[1]) not in used:
            own[k] = int(match[1])
            used.add(own[k])
    free = (n for n in itertools.count(FIRST_NUMBER) if n not in used)
    return [own[k] if k in own else next(free) for k in range(len(ids))]


def _shortest(x: np.float32) -> str:
    return np.format_float_positional(x, unique=True, trim="-")


def corner_text(corners: np.ndarray) -> str:
    """Cornell rectangle lines; each float32 is written in the shortest form that reads back exactly."""
    values = np.asarray(corners, np.float32).reshape(-1, 2)
    return "".join(f"{_shortest(x)} {_shortest(y)}\n" for x, y in values)


@contextmanager
def staged_folder(out: Path, overwrite: bool) -> Iterator[Path]:
    """A temporary folder next to `out`, renamed to `out` when the block succeeds, removed when it fails."""
    if out.exists() and not out.is_dir():
        raise GraspDataError("exists and is not a folder", out)
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise GraspDataError("folder exists and is not empty (use --overwrite to replace it)", out)
    tmp = temporary_path(out)
    try:
        tmp.mkdir(parents=True)
    except OSError as exc:
        raise GraspDataError(f"cannot create output folder ({exc.strerror})", out) from None
    try:
        yield tmp
        _replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _replace(tmp: Path, out: Path) -> None:
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    if out.is_dir() and any(out.iterdir()):
        out.rename(old)
    os.replace(tmp, out)
    shutil.rmtree(old, ignore_errors=True)


def export_cornell(
    path: str | Path,
    out: str | Path,
    *,
    overwrite: bool = False,
    raw_depth: bool = False,
    progress: bool = True,
) -> list[str]:
    """Export every sample of a unified file to a flat Cornell folder; returns warnings for the user.

    Depth is depth_filled (hole-free, as GG-CNN's tiffs are) unless `raw_depth` (NaN holes kept).
    """
    out = Path(out)
    with GraspFile(path) as f:
        warnings = _cornell_warnings(f)
        depth_field = "depth" if raw_depth else "depth_filled"
        numbers = cornell_numbers(f.ids)
        objects = []
        with staged_folder(out, overwrite) as tmp:
            for i, n in enumerate(tqdm(numbers, desc="export", unit="sample", disable=not progress)):
                values = f.read(i, ("rgb", depth_field, "object_id"))
                _write_sample(tmp / f"pcd{n:04d}", values["rgb"], values[depth_field], f.grasps(i))
                objects.append((n, values["object_id"]))
            if any(obj for _, obj in objects):
                (tmp / "z.txt").write_text("".join(f"{n:04d} {obj}\n" for n, obj in objects if obj))
    return warnings


def _cornell_warnings(f: GraspFile) -> list[str]:
    warnings = []
    if f.image_size != CORNELL_SIZE:
        h, w = f.image_size
        warnings.append(f"{f.path}: images are {h}x{w}; Cornell tools expect 480x640")
    if f.attrs.get("depth_kind") != "range":
        warnings.append(f"{f.path}: depth is {f.attrs.get('depth_kind')}; Cornell tiffs are read as range")
    return warnings


def _write_sample(stem: Path, rgb: np.ndarray, depth: np.ndarray, grasps) -> None:
    if not cv2.imwrite(f"{stem}r.png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise GraspDataError("cannot write image", f"{stem}r.png")
    Path(f"{stem}cpos.txt").write_text(corner_text(grasps.corners[grasps.positive]))
    Path(f"{stem}cneg.txt").write_text(corner_text(grasps.corners[~grasps.positive]))
    tifffile.imwrite(f"{stem}d.tiff", np.asarray(depth, np.float32))


EXPORTERS = {"cornell": export_cornell}
