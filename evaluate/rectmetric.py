"""The rectangle metric of a predictions file against a unified data file (Cornell/Jacquard standard).

A predicted grasp is correct when some POSITIVE ground-truth rectangle of its sample lies within 30 degrees of
it (modulo 180) and overlaps it with IoU > 0.25; a sample is a hit when one of its first K predictions is
correct. docs/evaluate.md ("The rectangle metric") describes every choice made here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluate.predictions import Predictions, read_predictions
from evaluate.rectiou import batch_polygon_iou, iou_upper_bound, pixel_iou_upper_bound
from evaluate.stats import wilson_interval
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.geometry import (
    ANGLE_THRESHOLD,
    ANGLE_TOLERANCE,
    IOU_THRESHOLD,
    angle_diff,
    params_to_corners,
    raster_iou,
)

IOU_KINDS = ("exact", "legacy")
CONFIDENCE = 0.95
IOU_TOLERANCE = 1e-9  # an IoU of 0.25 computed with rounding noise is not above 0.25
_REACH_MARGIN = 1.0  # px: rectangles farther apart than their half-diagonals plus this share no pixel
_PAIRS = 1 << 19  # prediction-truth pairs examined per block
_ROUNDS = ((0, 1), (1, 4), (4, np.inf))  # ranks of each prediction's candidates tried in turn


@dataclass
class Truth:
    """The positive ground-truth rectangles of every sample of a data file, CSR by sample, read once."""

    params: np.ndarray  # (P, 5) float32, as stored
    start: np.ndarray  # (N,) first row of each sample's positives
    count: np.ndarray  # (N,) how many positives each sample has


def read_truth(data: GraspFile) -> Truth:
    """Read /grasps/offsets, params and positive in one go and keep the positives."""
    group = data.h5["grasps"]
    offsets = group["offsets"][:].astype(np.int64)
    positive = group["positive"][:].astype(bool)
    before = np.concatenate([[0], np.cumsum(positive)])  # positives before each row
    start = before[offsets[:-1]]
    return Truth(group["params"][:][positive], start, before[offsets[1:]] - start)


def correct(sample: np.ndarray, params: np.ndarray, truth: Truth, iou: str = "exact") -> np.ndarray:
    """(P,) whether each predicted rectangle (P, 5) of data sample `sample` (P,) is correct."""
    if iou not in IOU_KINDS:
        raise ValueError(f"iou must be one of {IOU_KINDS}, not {iou!r}")
    params = np.asarray(params, dtype=np.float64).reshape(-1, 5)
    out = np.zeros(len(params), bool)
    pairs = truth.count[sample]
    ends = np.cumsum(pairs)
    lo = 0
    while lo < len(params):  # blocks of predictions holding about _PAIRS candidate pairs
        hi = max(int(np.searchsorted(ends, ends[lo] - pairs[lo] + _PAIRS, side="right")), lo + 1)
        block = slice(lo, hi)
        out[block] = _correct_block(sample[block], params[block], truth, iou)
        lo = hi
    return out


def _candidates(sample: np.ndarray, params: np.ndarray, truth: Truth) -> tuple[np.ndarray, np.ndarray]:
    """(prediction, truth row) pairs that pass the angle test and whose rectangles can overlap."""
    n_pairs = truth.count[sample]
    pred = np.repeat(np.arange(len(params)), n_pairs)
    within = np.arange(len(pred)) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
    row = np.repeat(truth.start[sample], n_pairs) + within
    close = angle_diff(params[pred, 2], truth.params[row, 2]) <= ANGLE_THRESHOLD + ANGLE_TOLERANCE
    pred, row = pred[close], row[close]
    a, b = params[pred], truth.params[row].astype(np.float64)
    reach = 0.5 * (np.hypot(a[:, 3], a[:, 4]) + np.hypot(b[:, 3], b[:, 4])) + _REACH_MARGIN
    near = np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1]) <= reach
    return pred[near], row[near]


def _correct_block(sample: np.ndarray, params: np.ndarray, truth: Truth, iou: str) -> np.ndarray:
    pred, row = _candidates(sample, params, truth)
    bound_fn = iou_upper_bound if iou == "exact" else pixel_iou_upper_bound
    bound = bound_fn(params[pred], truth.params[row].astype(np.float64))
    keep = bound > IOU_THRESHOLD  # pairs at or below the threshold cannot be correct
    order = np.lexsort((-bound[keep], pred[keep]))  # per prediction, the most promising truth first
    pred, row = pred[keep][order], row[keep][order]
    settle = _settle_exact if iou == "exact" else _settle_legacy
    return settle(pred, params_to_corners(params), params_to_corners(truth.params[row].astype(np.float64)))


def _settle_exact(pred: np.ndarray, pred_corners: np.ndarray, truth_corners: np.ndarray) -> np.ndarray:
    """Exact IoU of the candidate pairs (sorted by prediction), in rounds of each prediction's best first."""
    out = np.zeros(len(pred_corners), bool)
    rank = np.arange(len(pred)) - np.searchsorted(pred, pred)
    for lo, hi in _ROUNDS:
        todo = np.flatnonzero((rank >= lo) & (rank < hi) & ~out[pred])
        exact = batch_polygon_iou(pred_corners[pred[todo]], truth_corners[todo])
        out[pred[todo[exact > IOU_THRESHOLD + IOU_TOLERANCE]]] = True
    return out


def _settle_legacy(pred: np.ndarray, pred_corners: np.ndarray, truth_corners: np.ndarray) -> np.ndarray:
    """Legacy IoU pair by pair, stopping at each prediction's first correct truth."""
    out = np.zeros(len(pred_corners), bool)
    for p, corners in zip(pred, truth_corners, strict=True):
        if not out[p] and raster_iou(pred_corners[p], corners) > IOU_THRESHOLD + IOU_TOLERANCE:
            out[p] = True
    return out


def parse_split(text: str) -> tuple[str, str]:
    """'NAME/PART' -> (name, part); a one-line error otherwise."""
    name, sep, part = text.rpartition("/")
    if not (sep and name and part):
        raise GraspDataError(f"--split must be NAME/PART (e.g. image-80-10-10-seed0/test), not {text!r}")
    return name, part


def split_indices(data: GraspFile, text: str) -> np.ndarray:
    """The sample indices of /splits/NAME/PART, sorted; a one-line error naming the file when absent."""
    name, part = parse_split(text)
    group = data.h5.get("splits")
    if group is None or name not in group or part not in group[name]:
        have = [f"{n}/{p}" for n in (group or {}) for p in group[n]] if group is not None else []
        listed = ", ".join(have) if have else "none"
        raise GraspDataError(f"no split {text!r} in the file (it has: {listed})", data.path)
    index = np.unique(group[name][part][:].astype(np.int64))
    if len(index) and (index[0] < 0 or index[-1] >= len(data)):
        raise GraspDataError(f"split {text!r} holds indices outside 0..{len(data) - 1}", data.path)
    return index


def _strings(values: Any) -> np.ndarray:
    return np.asarray([v.decode() if isinstance(v, bytes) else str(v) for v in values], dtype=object)


def _tally(labels: np.ndarray, hit: np.ndarray, scored: np.ndarray, missing: np.ndarray) -> dict[str, Any]:
    """Per label (sorted): correct, scored, accuracy, ci, without_positive and missing, over one set."""
    names, inverse = np.unique(labels, return_inverse=True)

    def count(mask: np.ndarray) -> np.ndarray:
        return np.bincount(inverse, weights=mask, minlength=len(names)).astype(int)

    correct_n, scored_n = count(hit & scored), count(scored)
    without_n, missing_n = count(~scored), count(missing)
    return {
        str(name): _accuracy(int(correct_n[i]), int(scored_n[i]))
        | {"without_positive": int(without_n[i]), "missing": int(missing_n[i])}
        for i, name in enumerate(names)
    }


def _sources(ids: np.ndarray) -> np.ndarray:
    """The source of each sample: its id up to the first '/' ("cornell/pcd0100" -> "cornell"), "" without."""
    return np.asarray([s.split("/", 1)[0] if "/" in s else "" for s in ids], dtype=object)


def _objects(data: GraspFile, n: int) -> np.ndarray:
    samples = data.h5["samples"]
    return _strings(samples["object_id"][:]) if "object_id" in samples else np.full(n, "", dtype=object)


def _accuracy(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(k, n, CONFIDENCE)
    return {
        "correct": k,
        "scored": n,
        "accuracy": k / n if n else None,
        "ci": [lo, hi] if n else None,
    }


def _data_index(predictions: Predictions, ids: np.ndarray, data: GraspFile) -> np.ndarray:
    """The data file's index of each predicted sample id; a one-line error for ids the file does not hold."""
    index = {sample_id: i for i, sample_id in enumerate(ids)}
    unknown = [s for s in predictions.sample_id if s not in index]
    if unknown:
        raise GraspDataError(
            f"{len(unknown)} predicted sample id(s) are not in {data.path}, e.g. {unknown[0]!r} "
            "(predictions made on another file?)",
            predictions.path,
        )
    return np.asarray([index[s] for s in predictions.sample_id], np.int64)


def _scored_set(
    predictions: Predictions, data: GraspFile, split: str | None
) -> tuple[str | None, str | None, np.ndarray]:
    """(split, where it came from: "option" | "predictions" | None, the sample indices it holds)."""
    if split:
        return split, "option", split_indices(data, split)
    recorded = predictions.attrs.get("split") or None
    if recorded:
        return recorded, "predictions", split_indices(data, recorded)
    return None, None, np.arange(len(data))


def _hits(
    predictions: Predictions, data_index: np.ndarray, in_set: np.ndarray, truth: Truth, iou: str, top: int
) -> np.ndarray:
    """(N,) whether one of the first `top` predictions of each data sample in the set is correct.

    Rank by rank: the predictions ranked k are examined only for the samples not yet hit.
    """
    row_data = data_index[predictions.row_sample]
    rank = predictions.rank
    hit = np.zeros(len(in_set), bool)
    for k in range(top):
        rows = np.flatnonzero((rank == k) & in_set[row_data])
        rows = rows[~hit[row_data[rows]]]
        if not len(rows):
            break
        ok = correct(row_data[rows], predictions.params[rows], truth, iou)
        hit[row_data[rows][ok]] = True
    return hit


def score(
    predictions: Predictions, data: GraspFile, *, split: str | None = None, iou: str = "exact", top: int = 1
) -> dict[str, Any]:
    """The rectangle metric of `predictions` on `data` as a JSON-ready summary (see docs/evaluate.md).

    `split` ("NAME/PART") restricts the scored samples; without it the predictions file's own `split`
    attribute does, and without that every sample of the data file is scored.
    """
    if top < 1:
        raise ValueError(f"top must be >= 1, not {top}")
    ids = _strings(data.h5["samples/id"][:])
    data_index = _data_index(predictions, ids, data)
    split, split_from, scored_set = _scored_set(predictions, data, split)
    in_set = np.zeros(len(ids), bool)
    in_set[scored_set] = True
    truth = read_truth(data)
    hit = _hits(predictions, data_index, in_set, truth, iou, top)
    present = np.zeros(len(ids), bool)
    present[data_index] = True
    empty = np.zeros(len(ids), bool)
    empty[data_index[predictions.counts == 0]] = True

    positive = truth.count[scored_set] > 0
    scored, without_positive = scored_set[positive], scored_set[~positive]
    missing = scored[~present[scored]]
    masks = (hit[scored_set], positive, positive & ~present[scored_set])
    return {
        "predictions": str(predictions.path),
        "model": predictions.attrs.get("model", ""),
        "data": str(data.path),
        "split": split,
        "split_from": split_from,
        "iou": iou,
        "top": top,
        "iou_threshold": IOU_THRESHOLD,
        "angle_threshold_deg": round(float(np.degrees(ANGLE_THRESHOLD)), 9),
        "confidence": CONFIDENCE,
        **_accuracy(int(hit[scored].sum()), len(scored)),
        "samples": len(scored_set),
        "without_positive": len(without_positive),
        "without_positive_ids": [str(ids[i]) for i in without_positive],
        "missing": len(missing),
        "missing_ids": [str(ids[i]) for i in missing],
        "empty": int(empty[scored].sum()),
        "outside_split": int((present & ~in_set).sum()),
        "per_source": _tally(_sources(ids)[scored_set], *masks),
        "per_object": _tally(_objects(data, len(ids))[scored_set], *masks),
    }


def score_files(
    predictions: str | Path, data: str | Path, *, split: str | None = None, iou: str = "exact", top: int = 1
) -> dict[str, Any]:
    """`score` of a predictions file and a data file given by path."""
    pred = read_predictions(predictions)
    with GraspFile(data) as grasp_file:
        return score(pred, grasp_file, split=split, iou=iou, top=top)
