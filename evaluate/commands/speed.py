"""`grasp-eval speed --model BUNDLE [--data FILE] [--peer BUNDLE ...] [--device cpu|cuda] [--json]`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from evaluate.predict import sample_arrays
from evaluate.speed import measure, setup
from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.sim import scenes
from graspdata.sim.camera import Camera, CameraConfig, DepthNoise
from graspdata.sim.world import World


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "speed", help="milliseconds per stage and frames/s, against peers in the same run"
    )
    parser.add_argument("--model", type=Path, required=True, help="bundle directory")
    parser.add_argument(
        "--data", type=Path, help="images from this unified file (default: 4 simulated scenes)"
    )
    parser.add_argument("--images", type=int, default=4, help="how many images (default 4)")
    parser.add_argument(
        "--peer", type=Path, action="append", default=[], help="a peer bundle timed alongside"
    )
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--threads", type=int, default=0, help="torch threads (default: torch's)")
    parser.add_argument(
        "--warmup",
        type=int,
        default=4,
        help="untimed calls first, cycling through the images: at least --images warms every image (default 4)",
    )
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--sampling-repeats",
        type=int,
        default=1,
        help="passes of the sampling-evaluation baseline over the images, after the same warm-up (default 1)",
    )
    parser.add_argument("--no-sampling", action="store_true", help="skip the sampling-evaluation baseline")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("-o", "--output", type=Path, help="also write the result as JSON to this file")
    parser.set_defaults(func=run)


def simulated_images(n: int, seed: int = 0) -> list[dict[str, np.ndarray]]:
    """n rendered scenes of test objects, cycling through the four kinds, with noisy depth."""
    world, out = World(), []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        scenes.build(world, scenes.KINDS[i % len(scenes.KINDS)], rng, "test")
        camera = Camera.from_config(CameraConfig().jittered(), rng)
        frame = camera.render(world)
        depth = DepthNoise().apply(frame.depth, rng)
        out.append({"rgb": frame.rgb, "depth": depth, "camera_K": camera.K, "camera_pose": camera.pose})
    world.close()
    return out


def file_images(path: Path, n: int) -> list[dict[str, np.ndarray]]:
    with GraspFile(path) as f:
        return [sample_arrays(f, i) for i in range(min(n, len(f)))]


def _check(args: argparse.Namespace) -> None:
    """One-line errors for counts that would time nothing."""
    for flag, value, least in (("--images", args.images, 1), ("--repeats", args.repeats, 1),
                               ("--sampling-repeats", args.sampling_repeats, 1), ("--warmup", args.warmup, 0),
                               ("--threads", args.threads, 0)):  # fmt: skip
        if value < least:
            raise GraspDataError(f"{flag} must be at least {least}, not {value}")


def run(args: argparse.Namespace) -> int:
    _check(args)
    if args.threads:
        torch.set_num_threads(args.threads)
    images = file_images(args.data, args.images) if args.data else simulated_images(args.images)
    result = measure(
        str(args.model), images, peers=[str(p) for p in args.peer], device=args.device,
        warmup=args.warmup, repeats=args.repeats, sampling=not args.no_sampling,
        sampling_repeats=args.sampling_repeats,
    )  # fmt: skip
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_text(args.output, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2) if args.json else table(result))
    return 0


def table(result: dict) -> str:
    lines = [f"device {result['device']}, {result['threads']} threads, {setup(result)} (median ms, IQR)"]
    for name, m in result["models"].items():
        stages = ", ".join(f"{s} {v['median_ms']:.1f} ({v['iqr_ms']:.1f})" for s, v in m["stages"].items())
        lines.append(f"  {name:<28} {m['total']['median_ms']:8.1f} ms  {m['fps']:6.2f} frames/s   {stages}")
    if "ynet_vs_sampling" in result:
        r = result["ynet_vs_sampling"]
        lines.append(f"  Y-Net {r['ynet_ms']:.1f} ms against sampling evaluation {r['sampling_ms']:.1f} ms: "
                     f"{r['ratio']:.1f}x (the paper: 47 against 1,350 ms, 29x)")  # fmt: skip
    return "\n".join(lines)
