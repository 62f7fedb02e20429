"""Run a model over a unified file and write its ranked grasps as a predictions file (docs/FORMAT.md)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from evaluate.models import Predictor
from evaluate.predictions import PredictionWriter
from evaluate.rectmetric import split_indices
from graspdata.format import GraspFile
from train.bundle import Bundle

FIELDS = ("rgb", "depth", "depth_filled", "camera_K", "camera_pose", "instance_mask")


def folder_name(name: str) -> str:
    """The folder `grasp-eval ablate` and `grasp-eval crossval` give a data file's stem or a method's name."""
    return "".join(c if c.isalnum() else "-" for c in name).strip("-").lower()


def sample_arrays(data: GraspFile, i: int) -> dict:
    """What a predictor reads of sample i: the FIELDS, and the file's depth_kind (camera_z or range)."""
    return {**data.read(i, FIELDS), "depth_kind": str(data.attrs.get("depth_kind", "camera_z"))}


def check_size(model: str | Path | None, data: GraspFile) -> None:
    """Warn when the file's images differ in size from those the bundle was trained on (no bundle: nothing)."""
    if model is None:
        return
    seen = set()
    bundle = Bundle(model)
    for name in bundle.networks:
        seen |= {
            tuple(s) for s in bundle.entry(name).get("summary", {}).get("data", {}).get("image_sizes", [])
        }
    if seen and tuple(data.image_size) not in seen:
        trained = ", ".join(f"{h}x{w}" for h, w in sorted(seen))
        h, w = data.image_size
        print(
            f"grasp-eval: warning: {data.path} holds {h}x{w} images, the bundle was trained on {trained}; "
            "the detector resizes them and the crops follow the objects (docs/evaluate.md)",
            file=sys.stderr,
        )


def predict(
    predictor: Predictor,
    model: str | Path | None,
    data: GraspFile,
    out: Path,
    split: str = "",
    top: int = 5,
    progress: bool = True,
    timings: list[float] | None = None,
) -> Path:
    """Predictions of `predictor` for the samples of `split` (all when empty), best `top` per sample; the
    milliseconds of each call are appended to `timings` when given. `model`: the bundle the predictor runs
    (None for a baseline that needs none)."""
    indices = split_indices(data, split) if split else np.arange(len(data))
    check_size(model, data)
    attrs = {"model": "" if model is None else str(model), "model_name": predictor.name, "data": str(data.path), "split": split,
             "options": {**predictor.options, "top": top}}  # fmt: skip
    with PredictionWriter(out, attrs) as writer:
        for i in tqdm(
            indices.tolist(), desc=f"predict {predictor.name}", unit="sample", disable=not progress
        ):
            arrays = sample_arrays(data, i)
            start = time.perf_counter()
            grasps = predictor(arrays, top)
            if timings is not None:
                timings.append(1000 * (time.perf_counter() - start))
            params = np.stack([g.params for g in grasps]) if grasps else np.zeros((0, 5), np.float32)
            writer.add(data.ids[i], params, np.asarray([g.quality for g in grasps], np.float32))
    return out
