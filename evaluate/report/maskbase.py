"""The mask baselines of a rect run, computed by the report: a random grasp on each true object mask and the
mask heuristic (evaluate.baselines), scored by the same metric on the samples the run scored."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from evaluate.baselines import MaskBaseline
from evaluate.predict import sample_arrays
from evaluate.predictions import Predictions
from evaluate.rectmetric import read_truth, score, split_indices
from graspdata.format import GraspFile, mask_method
from graspdata.geometry import normalize_angle

NAMES = {"random": "random grasp on the true mask", "heuristic": "mask heuristic on the true mask"}
_SCORED: dict[tuple, dict[str, dict]] = {}  # (data file, mtime, split, iou, top) -> {baseline: summary}


def scored_indices(data: GraspFile, split: str | None) -> np.ndarray:
    """The samples a run scored: its split (all without one) with at least one positive rectangle."""
    indices = split_indices(data, split) if split else np.arange(len(data))
    return indices[read_truth(data).count[indices] > 0]


def predictions(kind: str, data: GraspFile, indices: np.ndarray, top: int, progress: bool) -> Predictions:
    """A mask baseline's ranked grasps for the samples `indices`, held in memory."""
    baseline, ids = MaskBaseline(kind), data.ids
    params, scores, offsets = [], [], [0]
    for i in tqdm(indices.tolist(), desc=f"baseline {kind}", unit="sample", disable=not progress):
        grasps = baseline(sample_arrays(data, i), top)
        params += [g.params for g in grasps]
        scores += [g.quality for g in grasps]
        offsets.append(offsets[-1] + len(grasps))
    p = np.asarray(params, np.float32).reshape(-1, 5)
    p[:, 2] = normalize_angle(p[:, 2].astype(np.float64))
    offsets_ = np.asarray(offsets, np.int64)
    return Predictions(Path(kind), {}, [ids[i] for i in indices], offsets_, p, np.asarray(scores, np.float32))


def _compute(path: Path, split: str | None, iou: str, top: int, progress: bool) -> dict[str, dict]:
    with GraspFile(path) as data:
        if mask_method(data) == "none":
            return {}
        indices = scored_indices(data, split)
        return {
            kind: score(predictions(kind, data, indices, top, progress), data, split=split, iou=iou, top=top)
            for kind in NAMES
        }


def baselines(
    path: Path, split: str | None, iou: str = "exact", top: int = 1, progress: bool = False
) -> dict[str, dict]:
    """{baseline: score summary} on `path`'s scored samples; {} when the file has no instance masks.

    Computed once per process for a file (as long as it is unchanged), split, IoU and top-K.
    """
    key = (path.resolve(), path.stat().st_mtime_ns, split, iou, top)
    if key not in _SCORED:
        _SCORED[key] = _compute(path, split, iou, top, progress)
    return dict(_SCORED[key])
