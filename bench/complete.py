"""Grasp completion speed: the checked heuristic's work (evaluate.baselines.heuristic_candidates, 24 candidates an
object, each completed and finger-checked) on a 480 x 640 scene of three objects, against the same code reading
every mask over the whole image (np.nonzero, full-image dilations and heuristic_candidates' distance transform
over the whole image, as before the masks were read within their boxes), in the same run, the repeats of the two
interleaved. Both must give the same grasps; the target is 2x. Exits 1 below it or on a
difference.
Usage: .venv/bin/python bench/complete.py [--repeats R]
"""

from __future__ import annotations

import argparse
import time
from contextlib import contextmanager

import numpy as np
from common import report, synthetic_sample

import evaluate.baselines as baselines
import evaluate.grasps as grasps
import graspdata.masks as masks_module
import graspdata.sim.labels as labels

FOCAL = 525.0  # px, a Kinect's


@contextmanager
def whole_image():
    """Every mask read over the whole image: the former implementation, with the same rules."""
    modules = (grasps, labels, masks_module, baselines)
    saved = [
        (m, name, getattr(m, name)) for m in modules for name in ("pixels", "bounds") if hasattr(m, name)
    ]
    for module, name, _ in saved:
        setattr(module, name, np.nonzero if name == "pixels" else whole)
    try:
        yield
    finally:
        for module, name, value in saved:
            setattr(module, name, value)


def whole(mask: np.ndarray, margin: int = 0) -> tuple[slice, slice]:
    """The whole image as a mask's window."""
    return slice(0, mask.shape[0]), slice(0, mask.shape[1])


def seconds(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def checked(masks: list[np.ndarray], depth: np.ndarray) -> list[tuple]:
    """Per object, the first of its 24 candidates whose fingers clear (as the sim's heuristic-checked)."""
    out = []
    for mask in masks:
        found = [
            grasps.complete(u, v, t, mask, depth, FOCAL) for u, v, t in baselines.heuristic_candidates(mask)
        ]
        g = grasps.clear_first(found, depth, FOCAL)[0]
        out.append((g.u, g.v, g.theta, g.opening, g.jaw, g.depth, g.opening_m))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sample = synthetic_sample(0, 8)
    depth, ids = sample.depth, sample.instance_mask
    masks = [ids == k for k in np.unique(ids) if k > 0]
    candidates = 24 * len(masks)
    fast, slow = [], []
    for _ in range(args.repeats):  # interleaved: a change of load meets both
        fast.append(seconds(lambda: checked(masks, depth)))
        with whole_image():
            slow.append(seconds(lambda: checked(masks, depth)))
    with whole_image():
        want = checked(masks, depth)
    same = checked(masks, depth) == want
    fast, slow = min(fast), min(slow)
    print(f"{len(masks)} objects, {candidates} candidates; the same grasps: {same}")
    ok = report("within the box", candidates / fast, "whole image", candidates / slow, "candidates/s", 2.0)
    return 0 if ok and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
