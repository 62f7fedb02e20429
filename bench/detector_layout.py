"""The detector at inference in channels-last memory (as the cascade runs it) against the same weights in the
default layout, in the same run, on the same rendered scenes, through the cascade's own detector stage, both
warmed up on every image, the order of the two alternating between repeats. Both must find the same objects
(scores within 1e-4, masks at most MAX_FLIPPED pixels apart). On CPU the stem's max-pool alone runs many times
faster channels-last, while the stage gains less and varies from run to run: the target is that it is no
slower (1.0x). Exits 1 below it or on a difference.
Usage: .venv/bin/python bench/detector_layout.py [--model BUNDLE] [--repeats R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from common import bundle_arguments, report

from evaluate.cascade import Cascade, CascadeOptions
from evaluate.cli import build_parser  # imports torchvision before any EGL renderer is loaded
from evaluate.commands.speed import simulated_images
from graspdata.threads import one_blas_thread

MAX_FLIPPED = 10  # mask pixels: float rounding flips a few at the threshold


Found = list[list[tuple[np.ndarray, float]]]  # per image, (mask, score) of each object


def detect(cascade: Cascade, images: list[dict]) -> tuple[list[float], Found]:
    """Milliseconds of the detector stage per image, and the objects found."""
    times, found = [], []
    with torch.no_grad():
        for arrays in images:
            filled = cascade.fit(arrays["depth"], arrays.get("camera_K"))
            start = time.perf_counter()
            objects = cascade.objects(arrays["rgb"], filled, None)
            times.append(1000 * (time.perf_counter() - start))
            found.append([(o.mask, o.score) for o in objects])
    return times, found


def flipped(a: Found, b: Found) -> int | None:
    """The most mask pixels that differ between two layouts' objects (None: other objects or scores beyond
    1e-4)."""
    worst = 0
    for x, y in zip(a, b, strict=True):
        if len(x) != len(y):
            return None
        for (m, s), (n, t) in zip(x, y, strict=True):
            if abs(s - t) > 1e-4:
                return None
            worst = max(worst, int(np.sum(m ^ n)))
    return worst


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    bundle_arguments(parser, peer=False)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    one_blas_thread()  # as the command lines run
    build_parser()
    if not (args.model / "bundle.json").is_file():
        print(f"bench/detector_layout.py: no bundle at {args.model}; run `make demo` first (or pass --model)")
        return 0
    images = simulated_images(4)
    first_look = CascadeOptions(second_look=0)  # the detector alone, both sides alike
    last = Cascade.from_bundle(args.model, options=first_look)
    plain = Cascade.from_bundle(args.model, options=first_look)
    plain.detector.to(memory_format=torch.contiguous_format)
    sides = {"channels-last": last, "default layout": plain}
    ms: dict[str, list[float]] = {name: [] for name in sides}
    found = {}
    for cascade in sides.values():
        detect(cascade, images)  # warm-up, every image
    for k in range(args.repeats):
        for name in sides if k % 2 else reversed(sides):
            times, found[name] = detect(sides[name], images)
            ms[name] += times
    worst = flipped(found["channels-last"], found["default layout"])
    same = worst is not None and worst <= MAX_FLIPPED
    print(
        f"the two layouts: {'other objects or scores' if worst is None else f'at most {worst} mask pixels apart'}"
    )
    rates = {name: 1000 / float(np.median(v)) for name, v in ms.items()}
    ok = report(
        "detector, channels-last",
        rates["channels-last"],
        "default layout",
        rates["default layout"],
        "frames/s",
        1.0,
    )
    return 0 if ok and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
