"""Scoring a Jacquard-size predictions file: `grasp-eval score` against a per-sample rect_match loop.

A synthetic unified file of Jacquard's shape (54,000 samples, about 115 positive rectangles each in a
1024 px frame, clustered on an object; tiny images, since scoring reads only /grasps) and a predictions file
with K grasps per sample near the truth. The baseline is the straightforward scorer: per sample, read its
grasps (GraspFile.grasps) and call graspdata.geometry.rect_match on each of its first K predictions; it runs
on the first --baseline samples and its rate is compared with the vectorised scorer's on the whole file.
Target: >= 20x the baseline for the exact IoU, >= 2x for the legacy IoU.
Run: .venv/bin/python bench/score.py [--samples 54000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from evaluate.predictions import PredictionWriter, read_predictions
from evaluate.rectmetric import score_files
from graspdata.format import GraspFile, GraspWriter
from graspdata.geometry import rect_match
from graspdata.sample import Grasps, Sample

TINY = (4, 4)


def synthetic_truth(rng: np.random.Generator, n: int, per_sample: int) -> list[np.ndarray]:
    """Per sample, rectangles scattered around an object centre, Jacquard-like sizes."""
    out = []
    for _ in range(n):
        m = int(rng.integers(per_sample // 2, per_sample * 3 // 2 + 1))
        centre = rng.uniform(300, 700, 2)
        out.append(
            np.column_stack(
                [
                    centre[0] + rng.normal(0, 40, m),
                    centre[1] + rng.normal(0, 40, m),
                    rng.uniform(0, np.pi, m),
                    rng.uniform(20, 100, m),
                    rng.uniform(10, 40, m),
                ]
            )
        )
    return out


def write_files(
    folder: Path, truth: list[np.ndarray], top: int, rng: np.random.Generator
) -> tuple[Path, Path]:
    data, pred = folder / "data.h5", folder / "pred.h5"
    rgb, depth = np.zeros((*TINY, 3), np.uint8), np.zeros(TINY, np.float32)
    with GraspWriter(data, TINY, depth_kind="camera_z") as writer:
        for i, params in enumerate(truth):
            grasps = Grasps.from_params(params, np.ones(len(params), bool))
            writer.append(Sample(f"jacquard/{i}", rgb, depth, grasps, object_id=f"o{i // 5}").complete())
    with PredictionWriter(pred, {"model": "synthetic", "data": str(data)}) as writer:
        for i, params in enumerate(truth):
            guess = params[rng.integers(len(params), size=top)].copy()
            guess[:, :2] += rng.normal(0, 8, (top, 2))
            guess[:, 2] = (guess[:, 2] + rng.normal(0, 0.4, top)) % np.pi
            guess[:, 3:] *= rng.uniform(0.6, 1.4, (top, 2))
            writer.add(f"jacquard/{i}", guess, rng.random(top))
    return data, pred


def baseline(data: Path, pred: Path, samples: int, top: int, iou: str) -> float:
    """Samples per second of the per-sample rect_match loop."""
    predictions = read_predictions(pred)
    start = time.perf_counter()
    with GraspFile(data) as f:
        for i in range(samples):
            grasps = f.grasps(i)
            positives = grasps.params[grasps.positive]
            params, _ = predictions.grasps(i)
            any(rect_match(p, positives, iou=iou) for p in params[:top])
    return samples / (time.perf_counter() - start)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=54_000)
    parser.add_argument("--grasps", type=int, default=115, help="mean positive rectangles per sample")
    parser.add_argument("--top", type=int, default=5, help="predictions per sample in the file")
    parser.add_argument("--baseline", type=int, default=300, help="samples the baseline loop scores")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    truth = synthetic_truth(rng, args.samples, args.grasps)
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        data, pred = write_files(Path(tmp), truth, args.top, rng)
        print(
            f"{args.samples} samples, {sum(map(len, truth))} positive rectangles, {args.top} predictions each"
        )
        for iou, top, target in (("exact", 1, 20), ("exact", args.top, 20), ("legacy", 1, 2)):
            start = time.perf_counter()
            summary = score_files(pred, data, iou=iou, top=top)
            rate = args.samples / (time.perf_counter() - start)
            base = baseline(data, pred, args.baseline, top, "polygon" if iou == "exact" else "raster")
            print(f"  {iou} top-{top}: accuracy {summary['accuracy']:.3f}")
            ok &= report(f"  score {iou} top-{top}", rate, "rect_match loop", base, "samples/s", target)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
