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
  lazy write  `--lazy` (writes base images and the rotation index)
and the training path, single process, each crop read with every field a Y-Net or Q-Net sample needs
(rgb, depth_filled, quality, angle, width; Y-Net itself takes rgb and the crop's angle bin, Q-Net depth_filled
and quality):
  lazy read   the lazy file's crops in file order; lazy rand: in a shuffled order
  fly read    the same crops cut on the fly from the plain source (`GraspFile.read_warped` with the scheme's
              own maps); fly rand: in a shuffled order
  ynet/qnet   lazy reads of the Y-Net (rgb + angle bin) and Q-Net (depth_filled + quality) fields alone
  full read   reading the materialised crops back
and prints crops/s, the ratio to the bare loop, and the projected time for the paper's 432,000 crops.
Each line is the best of --repeats runs. Targets: a lazy or on-the-fly crop read >= 0.5x bare, and the
materialised expand >= 0.5x bare (not reachable on a small machine: see docs/expand.md); exits 1 below them.
Usage: .venv/bin/python bench/expand.py [--samples N] [--grasps G] [--repeats R]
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
from common import SIZE, best_of, make_source, report

from graspdata.expand import ynet
from graspdata.expand.base import materialise
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.expand.ynet import crop_matrix
from graspdata.format import GraspFile
from graspdata.sample import Sample

PAPER_CROPS = 432_000
CROP_FIELDS = ("rgb", "depth_filled", "quality", "angle", "width")


def crop_jobs(path: Path, crop: int) -> list[tuple[Sample, list[np.ndarray]]]:
    """Every source sample with the matrices of its 180 x grasps crops (as the ynet-1deg scheme builds them)."""
    jobs = []
    with GraspFile(path) as f:
        for s in f:
            jobs.append((s, [crop_matrix(params, a, crop) for params in s.grasps.params for a in range(180)]))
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


def read_lazy(path: Path, order: list[int], fields: tuple[str, ...] = CROP_FIELDS) -> None:
    with GraspFile(path) as f:
        for i in order:
            f.read(i, fields)


def read_ynet(path: Path, order: list[int]) -> list[int]:
    """What a Y-Net sample takes: the crop's rgb and the angle bin of its one rectangle."""
    bins = []
    with GraspFile(path) as f:
        for i in order:
            f.read(i, ("rgb",))
            bins.append(int(f.grasps(i).angle_bin[0]))
    return bins


def fly_crops(path: Path, crop: int) -> list[tuple[int, int, np.ndarray]]:
    """(source sample, grasp, map) of every crop ynet-1deg makes, in the order it writes them."""
    with GraspFile(path) as f:
        return [
            (i, j, crop_matrix(params, a, crop))
            for i in range(len(f))
            for j, params in enumerate(f.grasps(i).params)
            for a in range(180)
        ]


def read_on_the_fly(path: Path, crops: list[tuple[int, int, np.ndarray]], crop: int) -> None:
    with GraspFile(path) as f:
        for i, j, matrix in crops:
            f.read_warped(i, CROP_FIELDS, matrix, (crop, crop), select=[j])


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
        order = list(range(n))
        shuffled = np.random.default_rng(0).permutation(n).tolist()
        crops = fly_crops(src, crop)
        lazy, full = tmp / "lazy.h5", tmp / "full.h5"
        times = {
            "bare": best(lambda: bare(jobs, crop, ("rgb", "depth", "depth_filled", "instance_mask"))),
            "bare-rgb": best(lambda: bare(jobs, crop, ("rgb",))),
            "no-write": best(lambda: no_write(src, crop)),
            "expand": best(lambda: run_expand(src, full)),
            "expand-lzf": best(lambda: run_expand(src, tmp / "lzf.h5", compression="lzf")),
            "lazy write": best(lambda: run_expand(src, lazy, lazy=True)),
            "zlib-1": n / zlib_rate(src, crop),
            "lazy read": best(lambda: read_lazy(lazy, order)),
            "lazy rand": best(lambda: read_lazy(lazy, shuffled)),
            "fly read": best(lambda: read_on_the_fly(src, crops, crop)),
            "fly rand": best(lambda: read_on_the_fly(src, [crops[k] for k in shuffled], crop)),
            "ynet read": best(lambda: read_ynet(lazy, shuffled)),
            "qnet read": best(lambda: read_lazy(lazy, shuffled, ("depth_filled", "quality"))),
            "full read": best(lambda: read_lazy(full, shuffled)),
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
    reads = [
        report(f"crop read, {name}", n / times[name], "bare warpAffine", n / times["bare"], "crops/s", 0.5)
        for name in ("lazy rand", "fly rand")
    ]
    return 0 if ok and any(reads) else 1


if __name__ == "__main__":
    raise SystemExit(main())
