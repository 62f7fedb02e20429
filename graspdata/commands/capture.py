"""`graspdata capture --kind K --scenes N --seed S --objects {train,test} -o DIR [--workers N] [--shard I/N]
[--randomize appearance,lighting,camera,depth|all|none]`."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from graspdata.atomic import claim_record
from graspdata.errors import GraspDataError
from graspdata.rawcapture import CAPTURE, write
from graspdata.sim.camera import CameraConfig
from graspdata.sim.capture import CAPTURE_KINDS, CaptureConfig, capture_scene, parse_kinds
from graspdata.sim.labels import LabelConfig
from graspdata.sim.objects import CATALOG_VERSION, SPLITS
from graspdata.sim.randomize import COMPONENTS, Randomization, parse_components
from graspdata.sim.viewpoint import ViewConfig, draw_view
from graspdata.sim.world import RENDERERS, World, resolve_renderer


def _shard(text: str) -> tuple[int, int]:
    index, sep, count = text.partition("/")
    try:
        i, n = int(index), int(count)
    except ValueError:
        i, n = -1, 0
    if not sep or n < 1 or not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"--shard must be I/N with 0 <= I < N, not {text!r}")
    return i, n


def _kinds(text: str) -> str:
    try:
        return parse_kinds(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _components(text: str) -> tuple[str, ...]:
    try:
        return parse_components(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "capture", help="capture labelled RGB-D scenes in PyBullet as raw capture folders"
    )
    parser.add_argument(
        "--kind",
        type=_kinds,
        default="mixed",
        help=f"scene kind: {', '.join(CAPTURE_KINDS)} (mixed cycles all four) or a comma list such as"
        " occluded,cluttered (scenes cycle through it)",
    )
    parser.add_argument("--scenes", type=int, required=True, help="number of scenes of the whole capture")
    parser.add_argument("--seed", type=int, default=0, help="capture seed (scene i uses (seed, i))")
    parser.add_argument("--objects", choices=SPLITS, default="train", help="object split to draw from")
    parser.add_argument("-o", "--output", type=Path, required=True, help="capture folder")
    parser.add_argument("--workers", type=int, default=None, help="PyBullet processes (default: all cores)")
    parser.add_argument(
        "--shard", type=_shard, default=(0, 1), metavar="I/N", help="capture scenes i with i %% N == I"
    )
    parser.add_argument(
        "--size", type=int, nargs=2, metavar=("H", "W"), default=(480, 640), help="image size"
    )
    parser.add_argument("--hfov", type=float, default=70.6, help="horizontal field of view, degrees")
    parser.add_argument("--camera-height", type=float, default=0.7, help="camera height above the table, m")
    parser.add_argument("--jitter", action="store_true", help="randomise the camera pose a little per scene")
    parser.add_argument("--no-noise", action="store_true", help="store clean depth (no noise, no holes)")
    parser.add_argument("--candidates", type=int, default=16, help="grasp trials per object")
    parser.add_argument(
        "--depth-format", choices=("png", "npy"), default="png", help="16-bit mm PNG or metres .npy"
    )
    parser.add_argument("--renderer", choices=RENDERERS, default="auto", help="EGL plugin or tiny renderer")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    _randomize_arguments(parser)
    parser.set_defaults(func=run)


def _randomize_arguments(parser: argparse.ArgumentParser) -> None:
    view = ViewConfig()
    group = parser.add_argument_group("domain randomisation (docs/capture.md)")
    group.add_argument(
        "--randomize",
        type=_components,
        default=(),
        metavar="LIST",
        help=f"components drawn per scene: a comma list of {', '.join(COMPONENTS)}, or all, or none (default)",
    )
    pair = {"type": float, "nargs": 2, "metavar": ("LO", "HI")}
    group.add_argument(
        "--height-range", **pair, default=view.height, help="camera: heights above the table, m"
    )
    group.add_argument(
        "--max-tilt",
        type=float,
        default=view.max_tilt_deg,
        help="camera: largest tilt from straight down, degrees",
    )
    group.add_argument(
        "--hfov-range", **pair, default=view.hfov_deg, help="camera: horizontal fields of view, deg"
    )


def config_from(args: argparse.Namespace) -> CaptureConfig:
    camera = CameraConfig(
        width=args.size[1], height=args.size[0], hfov_deg=args.hfov, height_m=args.camera_height
    )
    config = CaptureConfig(
        kind=args.kind,
        seed=args.seed,
        split=args.objects,
        camera=camera.jittered() if args.jitter else camera,
        labels=LabelConfig(candidates=args.candidates),
        depth_format=args.depth_format,
        randomize=Randomization(args.randomize, camera=_view(args)),
    )
    return replace(config, noise=None) if args.no_noise else config


def _view(args: argparse.Namespace) -> ViewConfig:
    return ViewConfig(
        height=tuple(args.height_range), max_tilt_deg=args.max_tilt, hfov_deg=tuple(args.hfov_range)
    )


def _check(args: argparse.Namespace) -> None:
    """One-line errors for settings that would otherwise capture nonsense or crash in a worker."""
    (h0, h1), (f0, f1), dr = args.height_range, args.hfov_range, args.randomize
    problems = {
        "--scenes must be at least 1": args.scenes < 1,
        "--size H W must both be at least 1": min(args.size) < 1,
        "--hfov must be between 0 and 180 degrees": not 0 < args.hfov < 180,
        "--camera-height must be positive": args.camera_height <= 0,
        "--candidates must not be negative": args.candidates < 0,
        "--height-range LO HI must be positive with LO <= HI": not 0 < h0 <= h1,
        "--max-tilt must be between 0 and 60 degrees": not 0 <= args.max_tilt < 60,
        "--hfov-range LO HI must lie between 0 and 180 degrees with LO <= HI": not 0 < f0 <= f1 < 180,
        "--jitter and --randomize camera both move the camera: choose one": args.jitter and "camera" in dr,
        "--no-noise and --randomize depth contradict each other: choose one": args.no_noise and "depth" in dr,
    }
    for message, bad in problems.items():
        if bad:
            raise GraspDataError(message)
    if "camera" in dr:
        _check_view(args)


def _check_view(args: argparse.Namespace) -> None:
    """Refuse camera ranges that cannot see the objects (the draw would fail in every worker)."""
    base = CameraConfig(width=args.size[1], height=args.size[0])
    try:
        draw_view(np.random.default_rng(0), base, _view(args))
    except ValueError as exc:
        raise GraspDataError(f"--height-range/--hfov-range: {exc}") from None


def run(args: argparse.Namespace) -> int:
    _check(args)
    config = config_from(args)
    out: Path = args.output
    renderer = resolve_renderer(args.renderer)
    _claim(
        out,
        {"scenes": args.scenes, "config": config.to_json(), "catalog": CATALOG_VERSION, "renderer": renderer},
    )
    shard, shards = args.shard
    mine = range(shard, args.scenes, shards)  # this shard's scenes
    todo = [i for i in mine if not (out / config.folder_name(i)).is_dir()]
    done = len(mine) - len(todo)
    workers = max(1, min(args.workers or os.cpu_count() or 1, len(todo) or 1))
    grasps = positives = 0
    bar = tqdm(total=len(todo), desc="capture", unit="scene", disable=args.quiet)
    for n, pos in _results(todo, config, out, renderer, workers):
        grasps, positives = grasps + n, positives + pos
        bar.update()
    bar.close()
    kept = f" ({done} already there)" if done else ""
    print(f"captured {len(todo)} scenes{kept} into {out}: {grasps} grasp trials, {positives} successful")
    return 0


def _claim(out: Path, record: dict) -> None:
    """Write DIR/capture.json, or check that an existing one describes the same capture."""
    path = out / CAPTURE
    normal = json.loads(json.dumps(record))
    claim_record(path, record, lambda old: _check_same(old, normal, path), "capture folder")


def _check_same(old: dict, new: dict, path: Path) -> None:
    """Resuming must capture the same scenes with the same renderer as the folder already holds."""
    if {**old, "renderer": None} != {**new, "renderer": None}:
        raise GraspDataError("holds a capture with other settings; use another folder", path)
    if old.get("renderer") != new["renderer"]:
        was = old.get("renderer") or "an unrecorded renderer"
        raise GraspDataError(
            f"holds a capture rendered with {was}, this run renders with {new['renderer']} (--renderer); "
            "one capture keeps one renderer: use another folder",
            path,
        )


_WORLD: World | None = None
_JOB: tuple[CaptureConfig, Path] | None = None


def _init(config: CaptureConfig, out: Path, renderer: str) -> None:
    global _WORLD, _JOB
    _WORLD = World(renderer)
    _JOB = (config, out)


def _release() -> None:
    global _WORLD
    if _WORLD is not None:
        _WORLD.close()
    _WORLD = None


def _work(index: int) -> tuple[int, int]:
    """Capture and write one scene (in a worker); returns (grasp trials, successes)."""
    config, out = _JOB
    captured = capture_scene(_WORLD, index, config)
    write(out / config.folder_name(index), captured.raw, config.depth_format)
    return len(captured.grasps), sum(g.success for g in captured.grasps)


def _results(todo: list[int], config: CaptureConfig, out: Path, renderer: str, workers: int):
    if workers <= 1:
        _init(config, out, renderer)
        try:
            yield from map(_work, todo)
        finally:
            _release()
        return
    ctx = multiprocessing.get_context("forkserver")
    with ctx.Pool(workers, initializer=_init, initargs=(config, out, renderer)) as pool:
        yield from pool.imap_unordered(_work, todo)
