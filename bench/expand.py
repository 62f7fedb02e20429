"""Y-Net expansion speed: materialised crops/s next to a bare cv2.warpAffine loop over the same crops.

Makes a synthetic Cornell-sized unified file, then times in the same run:
  bare        cv2.warpAffine of the crop's four image arrays (rgb, depth, depth_filled, instance_mask) from
              the source image, with the very matrices `graspdata expand` uses; nothing else
  bare-rgb    the same loop over rgb only
  no-write    the expansion's own per-crop work (window, warps, labels, camera) without writing
  zlib-1      compressing the crops' seven image arrays as the file stores them, one thread (the floor
              that gzip output puts under the materialised writer on one core)
  expand      `graspdata expand --scheme ynet-1deg` end to end (read, warp, labels, gzip, write, close)
  expand-lzf  the same with --compression lzf
  lazy        `--lazy` (writes base images and the rotation index), and reading its crops back, next to
              reading the materialised crops back
and prints crops/s, the ratio to the bare loop, and the projected time for the paper's 432,000 crops.
Each line is the best of --repeats runs. Target: expand >= 0.5x bare; exits 1 below it. Usage: .venv/bin/python bench/expand.py [--samples N] [--grasps G] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import zlib
from functools import partial
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import best_of, report

from graspdata.expand import ynet
from graspdata.expand.base import materialise
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.expand.transform import centre_of, rotation
from graspdata.format import GraspFile, GraspWriter
from graspdata.sample import Grasps, Sample

PAPER_CROPS = 432_000
SIZE = (480, 640)


def synthetic_sample(i: int, grasps: int) -> Sample:
    """A table with boxes: smooth shading plus sensor noise, so it compresses like a photograph."""
    rng = np.random.default_rng(i)
    h, w = SIZE
    shade = cv2.resize(rng.random((6, 8)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    rgb = np.dstack([shade * 120 + 60 + 20 * c for c in range(3)])
    depth = np.full((h, w), 0.7, np.float32) + np.linspace(0, 0.05, h, dtype=np.float32)[:, None]
    mask = np.zeros((h, w), np.uint16)
    for k in range(1, 4):
        x, y = rng.integers(120, 480), rng.integers(100, 340)
        box = cv2.boxPoints(((float(x), float(y)), (80.0, 50.0), float(rng.uniform(0, 180)))).astype(np.int32)
        cv2.fillPoly(rgb, [box], tuple(float(v) for v in rng.integers(30, 220, 3)))
        cv2.fillPoly(depth, [box], 0.62)
        cv2.fillPoly(mask, [box], k)
    rgb = np.clip(rgb + rng.normal(0, 3, rgb.shape), 0, 255).astype(np.uint8)
    depth[rng.random((h, w)) < 0.01] = np.nan
    params = np.column_stack(
        [
            rng.uniform(150, 490, grasps),
            rng.uniform(120, 360, grasps),
            rng.uniform(0, np.pi, grasps),
            rng.uniform(30, 70, grasps),
            rng.uniform(12, 25, grasps),
        ]
    )
    g = Grasps.from_params(params, np.ones(grasps, bool))
    return Sample(f"bench/{i:04d}", rgb, depth, g, object_id=f"o{i}", instance_mask=mask).complete()


def make_source(path: Path, samples: int, grasps: int) -> Path:
    with GraspWriter(path, SIZE, depth_kind="camera_z", sources=[{"kind": "bench"}]) as w:
        for i in range(samples):
            w.append(synthetic_sample(i, grasps))
    return path


def crop_jobs(path: Path, crop: int) -> list[tuple[Sample, list[np.ndarray]]]:
    """Every source sample with the matrices of its 180 x grasps crops (as the ynet-1deg scheme builds them)."""
    jobs = []
    with GraspFile(path) as f:
        for s in f:
            mats = []
            for cx, cy, _, opening, jaw in s.grasps.params.astype(np.float64):
                side = np.hypot(opening, jaw)
                mats += [
                    rotation(a, (cx, cy), scale=crop / side, to=centre_of((crop, crop))) for a in range(180)
                ]
            jobs.append((s, mats))
    return jobs


def bare(jobs, crop: int, fields: tuple[str, ...]) -> None:
    for s, mats in jobs:
        for m in mats:
            for name in fields:
                cv2.warpAffine(getattr(s, name), m, (crop, crop), flags=warp_flags(name))


def warp_flags(name: str) -> int:
    return cv2.INTER_NEAREST if name in ("depth", "instance_mask") else cv2.INTER_LINEAR


def no_write(path: Path, crop: int) -> None:
    options = ExpandOptions("ynet-1deg")
    with GraspFile(path) as f:
        for i, s in enumerate(f):
            base, _ = ynet.base_of(s, i, options, (crop, crop))
            for out in base.outputs:
                materialise(base, out, (crop, crop), "full")


def zlib_rate(path: Path, crop: int, count: int = 360) -> float:
    """Crops/s of compressing rendered crops' image arrays (shuffle + zlib level 1), one thread."""
    options = ExpandOptions("ynet-1deg")
    with GraspFile(path) as f:
        base, _ = ynet.base_of(f.sample(0), 0, options, (crop, crop))
    crops = [materialise(base, out, (crop, crop), "full")[0] for out in base.outputs[:count]]
    fields = ("rgb", "depth", "depth_filled", "instance_mask", "quality", "angle", "width")
    t0 = time.perf_counter()
    for s in crops:
        for name in fields:
            a = getattr(s, name)
            zlib.compress(a.view(np.uint8).reshape(-1, a.itemsize).T.tobytes(), 1)
    return len(crops) / (time.perf_counter() - t0)


def run_expand(src: Path, out: Path, **kwargs) -> None:
    expand(src, out, ExpandOptions("ynet-1deg", progress=False, **kwargs))


def read_all(path: Path) -> None:
    with GraspFile(path) as f:
        for i in range(len(f)):
            f.read(i, ("rgb", "depth_filled", "angle"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2)
    parser.add_argument("--grasps", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs per line")
    args = parser.parse_args()
    crop, cores = 112, os.cpu_count() or 1
    best = partial(best_of, repeats=args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = make_source(tmp / "src.h5", args.samples, args.grasps)
        jobs = crop_jobs(src, crop)
        n = sum(len(m) for _, m in jobs)
        times = {
            "bare": best(lambda: bare(jobs, crop, ("rgb", "depth", "depth_filled", "instance_mask"))),
            "bare-rgb": best(lambda: bare(jobs, crop, ("rgb",))),
            "no-write": best(lambda: no_write(src, crop)),
            "expand": best(lambda: run_expand(src, tmp / "full.h5")),
            "expand-lzf": best(lambda: run_expand(src, tmp / "lzf.h5", compression="lzf")),
            "lazy write": best(lambda: run_expand(src, tmp / "lazy.h5", lazy=True)),
            "zlib-1": n / zlib_rate(src, crop),
            "lazy read": best(lambda: read_all(tmp / "lazy.h5")),
            "full read": best(lambda: read_all(tmp / "full.h5")),
        }
        sizes = {k: (tmp / f).stat().st_size / n for k, f in (("expand", "full.h5"), ("lazy", "lazy.h5"))}
    print(f"{n} crops of {crop}x{crop} from {args.samples} images {SIZE[1]}x{SIZE[0]}, {cores} cores")
    print(f"{'':12s} {'crops/s':>9s} {'x bare':>7s} {'432k crops':>11s}")
    for name, t in times.items():
        print(f"{name:12s} {n / t:9.0f} {times['bare'] / t:7.2f} {PAPER_CROPS * t / n / 60:9.1f} min")
    print(f"bytes per crop: materialised {sizes['expand'] / 1e3:.1f} kB, lazy {sizes['lazy'] / 1e3:.2f} kB")
    ok = report(
        "ynet-1deg materialised", n / times["expand"], "bare warpAffine", n / times["bare"], "crops/s", 0.5
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
