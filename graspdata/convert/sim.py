"""Self-captured RGB-D: a folder of raw capture scene folders (graspdata capture, or a camera rig).

See docs/capture.md for the raw format. Depth keeps the kind camera.json declares (camera_z for PyBullet and
most RGB-D cameras); instance masks come from mask.png. /samples/object_id is the sorted, '+'-joined names of
the scene's objects (just the name for a single-object scene); a grasp's instance is the mask id of its object.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from graspdata.convert.engine import ConvertOptions, Loaded, Target, run
from graspdata.errors import GraspDataError, SampleError
from graspdata.output import Report
from graspdata.rawcapture import CAMERA, CAPTURE, read, read_json, scene_renderer
from graspdata.sample import Grasps, Sample

KIND = "sim"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--mask-method",
        default="simulator",
        help="how mask.png was made, stored as /samples/instance_mask's 'method' (default: simulator)",
    )


def scene_folders(src: Path) -> list[Path]:
    """The scene folders of a capture (non-hidden subfolders, sorted), or src itself if it is one."""
    if (src / CAMERA).exists():
        return [src]
    return sorted(p for p in src.iterdir() if p.is_dir() and not p.name.startswith("."))


def convert(
    src: str | Path, out: str | Path, options: ConvertOptions, mask_method: str = "simulator"
) -> Report:
    """Convert a capture folder into one unified file."""
    src = Path(src)
    if not src.is_dir():
        raise GraspDataError("no such capture folder", src)
    folders = scene_folders(src)
    if not folders:
        raise GraspDataError("no scene folders found", src)
    depth_kind = _depth_kind(folders)
    source = {"kind": KIND, "root": str(src.resolve()), "options": {"mask_method": mask_method}}
    if (src / CAPTURE).exists():
        source["capture"] = read_json(src / CAPTURE)
    renderer = _renderer(source.get("capture", {}), src, folders)
    if renderer is not None:
        source["renderer"] = renderer
    target = Target(depth_kind=depth_kind, sources=[source], instance_mask_method=mask_method)
    tasks = [(str(folder), depth_kind) for folder in folders]
    return run(tasks, load, out, target, options, desc=KIND)


def _renderer(capture: dict, src: Path, folders: list[Path]) -> str | None:
    """The one renderer that drew the scenes (capture.json, each scene.json), None if unrecorded.

    Renderers differ in their pixels (the tiny renderer samples pixel corners, EGL pixel centres; shading
    differs), so one file never mixes them.
    """
    seen: dict[str, Path] = {}
    if isinstance(capture.get("renderer"), str):
        seen[capture["renderer"]] = src / CAPTURE
    for folder in folders:
        name = scene_renderer(folder)
        if name is not None:
            seen.setdefault(name, folder)
    if len(seen) > 1:
        (a, where_a), (b, where_b) = list(seen.items())[:2]
        raise GraspDataError(
            f"scenes rendered with {a} ({where_a}) and with {b} ({where_b}) in one folder; "
            "convert each renderer's scenes into a file of its own",
            src,
        )
    return next(iter(seen), None)


def _depth_kind(folders: list[Path]) -> str:
    """The depth kind of the first readable camera.json (the file holds one kind)."""
    for folder in folders:
        try:
            return str(json.loads((folder / CAMERA).read_text()).get("depth_kind", "camera_z"))
        except (OSError, ValueError, AttributeError):
            continue
    return "camera_z"


def load(task: tuple[str, str]) -> Loaded:
    """One scene folder -> one sample; a bad folder raises SampleError (skipped, logged)."""
    folder, depth_kind = Path(task[0]), task[1]
    try:
        raw, warnings = read(folder)
    except SampleError as exc:
        raise SampleError(f"{exc.message}; scene skipped", exc.path, exc.line) from None
    if raw.depth_kind != depth_kind:
        raise SampleError(
            f"depth_kind {raw.depth_kind} differs from the file's {depth_kind}; scene skipped",
            folder / CAMERA,
        )
    names = sorted({raw.objects[k] for k in np.unique(raw.mask) if k in raw.objects})
    sample = Sample(
        id=f"{KIND}/{folder.name}",
        rgb=raw.rgb,
        depth=raw.depth,
        grasps=Grasps.from_params(raw.params, raw.positive, raw.instance, raw.score),
        object_id="+".join(names),
        source=str(folder),
        instance_mask=raw.mask,
        camera_K=raw.K.astype(np.float32),
        camera_pose=None if raw.pose is None else raw.pose.astype(np.float32),
    )
    return Loaded(sample, warnings)
