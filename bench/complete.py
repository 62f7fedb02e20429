"""Grasp completion speed: the checked heuristic's work (evaluate.baselines.heuristic_candidates, 24 candidates an
object, each completed and finger-checked) on a cluttered 480 x 640 scene, against the same code reading every
mask over the whole image (np.nonzero and full-image dilations, as before the masks were read within their
boxes), in the same run. Both must give the same grasps; the target is 2x. Exits 1 below it or on a difference.
Usage: .venv/bin/python bench/complete.py [--repeats R]
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager

import numpy as np
from common import best_of, report, synthetic_sample

import evaluate.grasps as grasps
import graspdata.sim.labels as labels
from evaluate.baselines import heuristic_candidates

FOCAL = 525.0  # px, a Kinect's


@contextmanager
def whole_image():
    """Every mask read over the whole image: the former implementation, with the same rules."""
    saved = grasps.pixels, grasps.bounds, labels.pixels
    grasps.pixels = labels.pixels = np.nonzero
    grasps.bounds = lambda mask, margin=0: (slice(None), slice(None))
    try:
        yield
    finally:
        grasps.pixels, grasps.bounds, labels.pixels = saved


def checked(masks: list[np.ndarray], depth: np.ndarray) -> list[tuple]:
    """Per object, the first of its 24 candidates whose fingers clear (as the sim's heuristic-checked)."""
    out = []
    for mask in masks:
        found = [grasps.complete(u, v, t, mask, depth, FOCAL) for u, v, t in heuristic_candidates(mask)]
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
    fast = best_of(lambda: checked(masks, depth), args.repeats)
    with whole_image():
        slow = best_of(lambda: checked(masks, depth), args.repeats)
        want = checked(masks, depth)
    same = checked(masks, depth) == want
    print(f"{len(masks)} objects, {candidates} candidates; the same grasps: {same}")
    ok = report("within the box", candidates / fast, "whole image", candidates / slow, "candidates/s", 2.0)
    return 0 if ok and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
