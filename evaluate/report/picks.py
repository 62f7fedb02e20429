"""The samples a rect run's figures show: the best and the worst by top-1 correctness, then IoU with the best
positive, ties broken by sample id, so the same run always shows the same samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaluate.cascade import Cascade
from evaluate.predict import sample_arrays
from evaluate.predictions import Predictions
from evaluate.rectiou import batch_polygon_iou
from evaluate.rectmetric import Truth, correct, read_truth
from evaluate.report.qmaps import qmaps
from evaluate.report.samples import Panel
from graspdata.format import GraspFile
from graspdata.geometry import params_to_corners


@dataclass
class Outcome:
    index: int  # in the data file
    sample_id: str
    correct: bool  # the top-1 prediction passes the run's metric
    iou: float  # exact IoU of the top-1 prediction with its best-overlapping positive (0 without one)


def _top1(pred: Predictions, ids: list[str], indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 5) the top-1 prediction of each sample of `indices`, and whether it has one."""
    where = {s: k for k, s in enumerate(pred.sample_id)}
    top1, has = np.zeros((len(indices), 5)), np.zeros(len(indices), bool)
    for n, i in enumerate(indices):
        k = where.get(ids[i])
        if k is not None and pred.counts[k]:
            top1[n], has[n] = pred.params[pred.offsets[k]], True
    return top1, has


def _best_iou(truth: Truth, i: int, rect: np.ndarray) -> float:
    lo, count = truth.start[i], truth.count[i]
    positives = params_to_corners(truth.params[lo : lo + count])
    return float(batch_polygon_iou(np.repeat(params_to_corners(rect), count, axis=0), positives).max())


def outcomes(pred: Predictions, data: GraspFile, indices: np.ndarray, iou: str) -> list[Outcome]:
    """Per sample of `indices` (each with a positive): is its top-1 prediction correct, and its exact IoU."""
    truth, ids = read_truth(data), data.ids
    top1, has = _top1(pred, ids, indices)
    ok = np.zeros(len(indices), bool)
    ok[has] = correct(indices[has], top1[has], truth, iou)
    return [
        Outcome(int(i), ids[i], bool(ok[n]), _best_iou(truth, int(i), top1[n]) if has[n] else 0.0)
        for n, i in enumerate(indices)
    ]


def pick(results: list[Outcome], k: int) -> tuple[list[Outcome], list[Outcome]]:
    """The k best (correct first, then the highest IoU) and the k worst of the others; ties by sample id."""
    best = sorted(results, key=lambda o: (not o.correct, -o.iou, o.sample_id))[:k]
    chosen = {o.index for o in best}
    rest = [o for o in results if o.index not in chosen]
    return best, sorted(rest, key=lambda o: (o.correct, o.iou, o.sample_id))[:k]


def panels(pred: Predictions, data: GraspFile, chosen: list[Outcome], cascade: Cascade | None) -> list[Panel]:
    """The figure panels of the chosen samples (with Q-Net's maps when a cascade is given)."""
    truth = read_truth(data)
    where = {s: k for k, s in enumerate(pred.sample_id)}
    out = []
    for o in chosen:
        arrays = sample_arrays(data, o.index)
        k = where.get(o.sample_id)
        params = pred.grasps(k)[0] if k is not None else np.zeros((0, 5), np.float32)
        lo, count = truth.start[o.index], truth.count[o.index]
        caption = f"top-1 {'correct' if o.correct else 'wrong'}, IoU {o.iou:.2f}; {len(params)} predictions"
        maps = qmaps(cascade, arrays) if cascade is not None else None
        out.append(Panel(o.sample_id, arrays["rgb"], params, truth.params[lo : lo + count], caption, maps))
    return out
