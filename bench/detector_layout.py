"""The detector at inference in channels-last memory (as the cascade runs it) against the same weights in the
default layout, in the same run, the repeats of the two interleaved, on the same rendered scenes, through the
cascade's own detector stage. Both must find the same objects (masks within 1% of their pixels). On CPU the
stem's max-pool alone runs many times faster channels-last; the target is 1.05x on the stage. Exits 1 below it
or on a difference.
Usage: .venv/bin/python bench/detector_layout.py [--model BUNDLE] [--repeats R]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from common import report

from evaluate.cascade import Cascade
from evaluate.cli import build_parser  # imports torchvision before any EGL renderer is loaded
from evaluate.commands.speed import simulated_images
from graspdata.threads import one_blas_thread

DEMO = Path(__file__).resolve().parents[1] / "demo" / "bundles"


def detect(cascade: Cascade, images: list[dict]) -> tuple[list[float], list[list[np.ndarray]]]:
    """Milliseconds of the detector stage per image, and the masks found."""
    times, masks = [], []
    with torch.no_grad():
        for arrays in images:
            filled = cascade.fit(arrays["depth"], arrays.get("camera_K"))
            start = time.perf_counter()
            found = cascade.objects(arrays["rgb"], filled, None)
            times.append(1000 * (time.perf_counter() - start))
            masks.append([o.mask for o in found])
    return times, masks


def agree(a: list[list[np.ndarray]], b: list[list[np.ndarray]]) -> bool:
    """The same objects in every image, each mask differing in at most 1% of its pixels."""
    return all(
        len(x) == len(y) and all(np.sum(m ^ n) <= 0.01 * max(m.sum(), 1) for m, n in zip(x, y, strict=True))
        for x, y in zip(a, b, strict=True)
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=DEMO / "cascade")
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    one_blas_thread()  # as the command lines run
    build_parser()
    if not (args.model / "bundle.json").is_file():
        print(f"bench/detector_layout.py: no bundle at {args.model}; run `make demo` first (or pass --model)")
        return 0
    images = simulated_images(4)
    last = Cascade.from_bundle(args.model)
    plain = Cascade.from_bundle(args.model)
    plain.detector.to(memory_format=torch.contiguous_format)
    ms: dict[str, list[float]] = {"channels-last": [], "default layout": []}
    found = {}
    for cascade in (last, plain):
        detect(cascade, images[:2])  # warm-up
    for _ in range(args.repeats):
        for name, cascade in (("channels-last", last), ("default layout", plain)):
            times, found[name] = detect(cascade, images)
            ms[name] += times
    same = agree(found["channels-last"], found["default layout"])
    if not same:
        print("the two layouts found different objects")
    rates = {name: 1000 / float(np.median(v)) for name, v in ms.items()}
    ok = report(
        "detector, channels-last",
        rates["channels-last"],
        "default layout",
        rates["default layout"],
        "frames/s",
        1.05,
    )
    return 0 if ok and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
