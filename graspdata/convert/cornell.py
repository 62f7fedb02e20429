"""Cornell grasp dataset (pcdNNNNr.png, cpos/cneg rectangles, PCD point clouds or d.tiff depth).

See docs/cornell.md. Depth `range` reproduces GG-CNN's tiffs; `camera_z` fits the camera to each point cloud
and stores K, the pose and optical-axis depth. If any sample cannot give camera_z (poor fit, no point cloud),
the whole file is converted with `range` instead, with a warning (under --strict that is fatal).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspdata.convert import engine
from graspdata.convert.background import object_mask
from graspdata.convert.cornell_files import (
    SIZE,
    read_background_mapping,
    read_depth_tiff,
    read_rectangles,
    read_rgb,
    read_z_txt,
)
from graspdata.convert.dlt import CameraFit
from graspdata.convert.engine import ConvertOptions, Loaded, Target
from graspdata.convert.pcd import camera_z_image, range_image, read_pcd
from graspdata.errors import GraspDataError, SampleError
from graspdata.labels import fill_depth
from graspdata.output import Report
from graspdata.sample import Grasps, Sample
from graspdata.segment import single_object
from graspdata.support import NoSupport, fit_support

KIND = "cornell"
DEPTH_MODES = ("range", "camera_z")
MASK_MODES = ("auto", "plate", "support", "none")
PLATE, SUPPORT = "background-subtraction", "support-segmentation"
MAX_RMS = 2.0
_FILE = re.compile(r"pcd(\d+)(?:r\.png|cpos\.txt|cneg\.txt|d\.tiff|\.txt)")


class CameraZUnavailable(GraspDataError):
    """A sample cannot give optical-axis depth: the whole file falls back to range."""


@dataclass(frozen=True)
class Task:
    """One Cornell image and everything its loader needs (picklable)."""

    number: str
    folder: Path
    depth: str = "range"
    max_rms: float = MAX_RMS
    object_id: str = ""
    masks: str = "none"  # plate (background subtraction), support (segmentation from the depth), none
    background: Path | None = None

    def file(self, suffix: str) -> Path:
        return self.folder / f"pcd{self.number}{suffix}"


@dataclass
class _Depth:
    image: np.ndarray
    fit: CameraFit | None = None
    notes: list[str] = field(default_factory=list)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--depth",
        choices=DEPTH_MODES,
        default="range",
        help="range: Euclidean range as GG-CNN's tiffs (default); camera_z: optical-axis depth via a camera fit",
    )
    parser.add_argument(
        "--z-txt", type=Path, default=None, help="z.txt of the processed release (image number, object id)"
    )
    parser.add_argument(
        "--masks",
        choices=MASK_MODES,
        default="auto",
        help="instance masks: auto (a background plate where one is mapped or given, else the support-surface "
        "segmentation), plate, support, none",
    )
    parser.add_argument(
        "--background",
        type=Path,
        default=None,
        metavar="PLATE",
        help="one background plate (an image of the empty scene) for every image without backgroundMapping.txt",
    )
    parser.add_argument(
        "--max-reprojection-error",
        type=float,
        default=MAX_RMS,
        metavar="PX",
        help=f"camera_z: worst acceptable RMS reprojection error of a camera fit (default {MAX_RMS})",
    )


def discover(src: Path) -> list[tuple[str, Path]]:
    """(image number, folder) of every sample in `src` (flat) or its numbered sub-folders 01..10, sorted."""
    folders = [src, *sorted(d for d in src.iterdir() if d.is_dir() and d.name.isdigit())]
    found: dict[str, Path] = {}
    for folder in folders:
        for path in folder.iterdir():
            match = _FILE.fullmatch(path.name)
            if match is None:
                continue
            number = match[1]
            if found.setdefault(number, folder) != folder:
                raise GraspDataError(f"pcd{number} is in both {found[number]} and {folder}", src)
    if not found:
        raise GraspDataError("no Cornell files (pcdNNNNr.png, pcdNNNNcpos.txt) found", src)
    return sorted(found.items())


def load(task: Task) -> Loaded:
    """Read one Cornell sample; SampleError when it is unusable."""
    rgb_path = task.file("r.png")
    rgb = read_rgb(rgb_path)
    pos, warnings = read_rectangles(_required(task.file("cpos.txt")))
    neg = np.zeros((0, 4, 2))
    cneg = task.file("cneg.txt")
    if cneg.exists():
        neg, more = read_rectangles(cneg)
        warnings += more
    else:
        warnings.append(f"{cneg}: missing; no negative rectangles")
    if len(pos) == 0:
        raise SampleError("no usable positive rectangle", task.file("cpos.txt"))
    depth = _depth(task)
    mask, more = _mask(task, rgb, depth)
    warnings += more
    positive = np.arange(len(pos) + len(neg)) < len(pos)
    instance = np.full(len(positive), -1 if mask is None else 1, np.int32)
    sample = Sample(
        id=f"cornell/pcd{task.number}",
        rgb=rgb,
        depth=depth.image,
        grasps=Grasps.from_corners(np.concatenate([pos, neg]), positive, instance),
        object_id=task.object_id,
        source=str(rgb_path),
        instance_mask=mask,
    )
    if depth.fit is not None:
        sample.camera_K = depth.fit.K.astype(np.float32)
        sample.camera_pose = depth.fit.pose.astype(np.float32)
        sample.extra["reprojection_error"] = np.float32(depth.fit.rms)
    return Loaded(sample, warnings, depth.notes)


def _required(path: Path) -> Path:
    if not path.exists():
        raise SampleError("missing grasp rectangles file", path)
    return path


def _depth(task: Task) -> _Depth:
    pcd, tiff = task.file(".txt"), task.file("d.tiff")
    if not pcd.exists() and not tiff.exists():
        raise SampleError(f"missing depth (neither {pcd.name} nor {tiff.name})", task.folder)
    if task.depth == "camera_z":
        if not pcd.exists():
            raise CameraZUnavailable("no point cloud, so no camera fit", pcd)
        image, fit = camera_z_image(read_pcd(pcd), SIZE)
        if not fit.rms <= task.max_rms:
            raise CameraZUnavailable(
                f"camera fit RMS reprojection error {fit.rms:.3g} px > {task.max_rms:g} px", pcd
            )
        return _Depth(image, fit, [f"note: {pcd}: camera fit RMS reprojection error {fit.rms:.3f} px"])
    if pcd.exists():
        return _Depth(range_image(read_pcd(pcd), SIZE))
    return _Depth(read_depth_tiff(tiff))


def _mask(task: Task, rgb: np.ndarray, depth: _Depth) -> tuple[np.ndarray | None, list[str]]:
    """Instance mask (object = 1) by background subtraction or support segmentation, and why there is none."""
    where = task.file("r.png")
    if task.masks == "none":
        return None, []
    if task.masks == "plate":
        if task.background is None:
            return None, [f"{where}: no background plate mapped; no instance mask"]
        try:
            plate = read_rgb(task.background)
        except SampleError as exc:
            return None, [f"{exc}; no instance mask for {where.name}"]
        mask = object_mask(rgb, plate)
        found = "background subtraction"
    else:
        mask, found = _segmented(rgb, depth), "the support-surface segmentation"
    if mask is None:
        return None, [f"{where}: {found} found no object; no instance mask"]
    return mask.astype(np.uint16), []


def _segmented(rgb: np.ndarray, depth: _Depth) -> np.ndarray | None:
    """The object standing on the support fitted to the sample's own depth (graspdata.segment)."""
    K = None if depth.fit is None else depth.fit.K
    kind = "camera_z" if depth.fit is not None else "range"
    try:
        support = fit_support(depth.image, K, kind)
    except NoSupport:
        return None
    return single_object(rgb, fill_depth(depth.image), support)


def tasks(
    src: Path,
    depth: str,
    max_rms: float,
    object_ids: dict[str, str],
    backgrounds: dict[str, Path] | None,
    masks: str = "none",
) -> list[Task]:
    """One task per image; `backgrounds` maps image numbers to plates (None: no plates)."""
    out = []
    for number, folder in discover(src):
        key = f"{int(number):04d}"
        plate = (backgrounds or {}).get(key)
        mode = "plate" if masks == "auto" and plate is not None else "support" if masks == "auto" else masks
        out.append(Task(number, folder, depth, max_rms, object_ids.get(key, ""), mode, plate))
    return out


def convert(
    src: str | Path,
    out: str | Path,
    options: ConvertOptions,
    depth: str = "range",
    z_txt: str | Path | None = None,
    max_reprojection_error: float = MAX_RMS,
    masks: str = "auto",
    background: str | Path | None = None,
) -> Report:
    """Convert a Cornell folder into a unified file at `out`."""
    src = Path(src).absolute()
    if depth not in DEPTH_MODES:
        raise GraspDataError(f"unknown depth mode {depth!r} (choose from {', '.join(DEPTH_MODES)})")
    if masks not in MASK_MODES:
        raise GraspDataError(f"unknown mask mode {masks!r} (choose from {', '.join(MASK_MODES)})")
    if not src.is_dir():
        raise GraspDataError("no such folder", src)
    object_ids = read_z_txt(Path(z_txt)) if z_txt is not None else {}
    backgrounds, warnings = _backgrounds(src, background)
    if warnings and options.strict:
        raise GraspDataError(f"{warnings[0]} (--strict)")
    opts = {
        "depth": depth,
        "z_txt": None if z_txt is None else str(z_txt),
        "max_reprojection_error": max_reprojection_error,
        "masks": masks,
        "background": None if background is None else str(Path(background).absolute()),
    }
    todo = tasks(src, depth, max_reprojection_error, object_ids, backgrounds, masks)
    if backgrounds is not None and masks == "auto":
        warnings += [
            f"{t.file('r.png')}: not in backgroundMapping.txt; its mask comes from the support-surface segmentation"
            for t in todo
            if t.masks == "support"
        ]
    method = _method({t.masks for t in todo})
    try:
        return _run(todo, out, options, src, opts, warnings, method)
    except CameraZUnavailable as exc:
        if options.strict:
            raise GraspDataError(f"{exc} (--strict)") from None
        fallback = f"{exc}: --depth camera_z is impossible for this sample, so the whole file uses range"
        todo = [dataclasses.replace(t, depth="range") for t in todo]
        opts = {**opts, "depth": "range", "depth_requested": depth}
        return _run(todo, out, options, src, opts, [*warnings, fallback], method)


def _method(modes: set[str]) -> str:
    """The instance_mask method attribute: the rules that made the file's masks, joined by '+'."""
    names = [name for mode, name in (("plate", PLATE), ("support", SUPPORT)) if mode in modes]
    return "+".join(names) or "none"


def _backgrounds(src: Path, background: str | Path | None) -> tuple[dict[str, Path] | None, list[str]]:
    """Image number -> plate: from backgroundMapping.txt, else `background` for every image, else None."""
    mapping, plates = src / "backgroundMapping.txt", src / "backgrounds"
    if mapping.is_file() and plates.is_dir():
        return read_background_mapping(mapping, plates)
    if background is None:
        return None, []
    plate = Path(background)
    if not plate.is_file():
        raise GraspDataError("no such background plate", plate)
    return {f"{int(number):04d}": plate for number, _ in discover(src)}, []


def _run(
    todo: list[Task],
    out: str | Path,
    options: ConvertOptions,
    src: Path,
    opts: dict,
    warnings: list[str],
    method: str,
) -> Report:
    target = Target(
        depth_kind=opts["depth"],
        sources=[{"kind": KIND, "root": str(Path(src).resolve()), "options": opts}],
        instance_mask_method=method,
        warnings=warnings,
    )
    return engine.run(todo, load, out, target, options, desc="cornell")
