"""One BLAS thread: the cascade and the peer per frame as shipped (graspdata.threads: numpy's OpenBLAS on one
thread) against the same calls with OpenBLAS on the threads it started with (every core, unless
OPENBLAS_NUM_THREADS says otherwise), in the same run, on the same rendered scenes, both warmed up on every
image, the order of the two alternating between repeats. Both must give the same grasps. OpenBLAS's idle
workers spin after each call and take cores from torch; the target is 1.1x on the cascade. Exits 1 below it,
on a difference, or when a bundle named is missing (0 without `make demo`'s).
Usage: .venv/bin/python bench/blas.py [--model BUNDLE] [--peer BUNDLE] [--repeats R]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from common import DEMO, bundle_arguments, report
from threadpoolctl import threadpool_limits

from evaluate.cli import build_parser  # imports torchvision before any EGL renderer is loaded
from evaluate.commands.speed import simulated_images
from evaluate.models import CascadePredictor, PeerPredictor, load_predictor
from graspdata.threads import blas_threads

Predict = Callable[[dict, int], list]


def frames(predict: Predict, images: list[dict], threads: int) -> tuple[list[float], str]:
    """Milliseconds per image with `threads` BLAS threads, and the grasps found (as text)."""
    times, grasps = [], []
    with threadpool_limits(threads, user_api="blas"):
        for arrays in images:
            start = time.perf_counter()
            grasps.append(predict(arrays, 5))
            times.append(1000 * (time.perf_counter() - start))
    return times, repr(grasps)


def compare(predict: Predict, images: list[dict], repeats: int, started: int) -> tuple[float, float, bool]:
    """Median ms with one BLAS thread and with `started`, and whether every pass found the same grasps."""
    ms: dict[int, list[float]] = {1: [], started: []}
    found = set()
    for threads in (1, started):
        frames(predict, images, threads)  # warm-up, every image
    for k in range(repeats):
        for threads in (1, started) if k % 2 else (started, 1):
            times, grasps = frames(predict, images, threads)
            ms[threads] += times
            found.add(grasps)
    return float(np.median(ms[1])), float(np.median(ms[started])), len(found) == 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    bundle_arguments(parser)
    parser.add_argument("--repeats", type=int, default=6)
    args = parser.parse_args()
    build_parser()
    started = blas_threads() or 1  # as OpenBLAS started, before a Cascade or Peer is made
    missing = [p for p in (args.model, args.peer) if not (p / "bundle.json").is_file()]
    if missing:
        print(f"bench/blas.py: no bundle at {missing[0]}; run `make demo` first (or pass --model, --peer)")
        return 1 if missing[0].parent != DEMO else 0  # a bundle named but absent is an error
    images = simulated_images(4)
    ok = True
    for path in (args.model, args.peer):
        # making a Cascade or Peer gives one BLAS thread to the process; each pass below sets its own
        predictor = load_predictor(str(path))
        if not isinstance(predictor, CascadePredictor | PeerPredictor):
            print(f"bench/blas.py: {path} is neither a cascade nor a peer")
            return 1
        one, every, same = compare(predictor, images, args.repeats, started)
        print(f"{predictor.name}: {one:.0f} ms a frame with one BLAS thread, {every:.0f} ms with {started}")
        if not same:
            print(f"{predictor.name}: the grasps differ between the two")
            ok = False
        if isinstance(predictor, CascadePredictor):
            ok &= report("one BLAS thread", 1000 / one, f"{started} threads", 1000 / every, "frames/s", 1.1)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
