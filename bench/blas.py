"""One BLAS thread: the cascade and the peer per frame as shipped (graspdata.threads: numpy's OpenBLAS on one
thread while they run) against the same calls with OpenBLAS on every core, as numpy starts it, in the same run,
the repeats of the two interleaved, on the same rendered scenes. Both must give the same grasps. OpenBLAS's
idle workers spin after each call and take cores from torch; the target is 1.1x on the cascade. Exits 1 below
it or on a difference.
Usage: .venv/bin/python bench/blas.py [--model BUNDLE] [--peer BUNDLE] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from common import report
from threadpoolctl import threadpool_limits

from evaluate.cli import build_parser  # imports torchvision before any EGL renderer is loaded
from evaluate.commands.speed import simulated_images
from evaluate.models import CascadePredictor, load_predictor

DEMO = Path(__file__).resolve().parents[1] / "demo" / "bundles"


def frame_ms(call, images: list[dict], wrapped: bool) -> tuple[list[float], list]:
    """Milliseconds per image and the grasps, through the shipped call or the one it wraps (every core)."""
    fn = call.__wrapped__.__get__(call.__self__) if wrapped else call
    times, grasps = [], []
    with threadpool_limits(len(os.sched_getaffinity(0)) if wrapped else None, user_api="blas"):
        for arrays in images:
            start = time.perf_counter()
            grasps.append(fn(arrays["rgb"], arrays["depth"], K=arrays.get("camera_K")))
            times.append(1000 * (time.perf_counter() - start))
    return times, grasps


def compare(name: str, call, images: list[dict], repeats: int) -> tuple[float, float, bool]:
    """Median ms shipped and with every BLAS thread, and whether the grasps agree."""
    ms = {False: [], True: []}
    same = True
    for _ in range(repeats):
        for wrapped in (True, False):
            times, grasps = frame_ms(call, images, wrapped)
            ms[wrapped] += times
            ms[(wrapped, "grasps")] = grasps
        same &= repr(ms[(True, "grasps")]) == repr(ms[(False, "grasps")])
    one, every = float(np.median(ms[False])), float(np.median(ms[True]))
    print(f"{name}: {one:.0f} ms a frame with one BLAS thread, {every:.0f} ms with every core's")
    return one, every, same


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=DEMO / "cascade")
    parser.add_argument("--peer", type=Path, default=DEMO / "grconvnet")
    parser.add_argument("--repeats", type=int, default=4)
    args = parser.parse_args()
    build_parser()
    if not (args.model / "bundle.json").is_file():
        print(f"bench/blas.py: no bundle at {args.model}; run `make demo` first (or pass --model)")
        return 0
    images = simulated_images(4)
    ok = True
    for path in (args.model, args.peer):
        if not (path / "bundle.json").is_file():
            continue
        predictor = load_predictor(str(path))
        model = predictor.cascade if isinstance(predictor, CascadePredictor) else predictor.peer
        for arrays in images[:2]:  # warm-up
            model(arrays["rgb"], arrays["depth"], K=arrays.get("camera_K"))
        one, every, same = compare(predictor.name, model.__call__, images, args.repeats)
        if not same:
            print(f"{predictor.name}: the grasps differ between the two")
            ok = False
        if isinstance(predictor, CascadePredictor):
            ok &= report("one BLAS thread", 1000 / one, "every core's", 1000 / every, "frames/s", 1.1)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
