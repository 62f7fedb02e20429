"""Speed per stage: warmed-up repeats over the same images, median and inter-quartile range of milliseconds.

Every model is timed on the same images in the same process, so ratios between them are meaningful even on a
noisy machine; the thread count and the device are part of the result.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import torch

from evaluate.cascade import first_look
from evaluate.models import CascadePredictor, Predictor, load_predictor


def summary(values: Sequence[float]) -> dict[str, float]:
    """Median and inter-quartile range (ms) of repeated timings."""
    q1, median, q3 = np.percentile(np.asarray(values, np.float64), [25, 50, 75])
    return {"median_ms": float(median), "iqr_ms": float(q3 - q1)}


def setup(result: dict) -> str:
    """What was timed how often, e.g. "4 images x 3 repeats after 4 warm-up calls", with the sampling baseline's
    own passes where they differ."""
    text = f"{result.get('images')} images x {result.get('repeats')} repeats after {result.get('warmup')} warm-up calls"
    s = result.get("sampling_setup")
    if not s or s["repeats"] == result.get("repeats"):
        return text
    return text + f" (the sampling baseline: {s['repeats']} {'pass' if s['repeats'] == 1 else 'passes'})"


def _stages(predictor: Predictor) -> dict[str, float]:
    watch = predictor.cascade.watch if isinstance(predictor, CascadePredictor) else predictor.peer.watch
    return dict(watch.ms)


def time_model(
    predictor: Predictor, images: list[dict[str, np.ndarray]], warmup: int, repeats: int
) -> dict[str, Any]:
    """Per-stage and end-to-end timings of `predictor` over `repeats` passes of `images` after `warmup` calls."""
    for k in range(warmup):
        predictor(images[k % len(images)], 1)
    totals, stages = [], {}
    for _ in range(repeats):
        for arrays in images:
            start = time.perf_counter()
            predictor(arrays, 1)
            totals.append(1000 * (time.perf_counter() - start))
            for name, ms in _stages(predictor).items():
                stages.setdefault(name, []).append(ms)
    total = summary(totals)
    return {
        "stages": {name: summary(v) for name, v in stages.items()},
        "total": total,
        "fps": 1000.0 / total["median_ms"] if total["median_ms"] else float("inf"),
        "calls": len(totals),
    }


def measure(
    model: str,
    images: list[dict[str, np.ndarray]],
    *,
    peers: Sequence[str] = (),
    device: str = "cpu",
    warmup: int = 4,
    repeats: int = 5,
    sampling: bool = True,
    sampling_repeats: int = 1,
) -> dict[str, Any]:
    """Timings of the model, the peers and (for a cascade) the sampling-evaluation baseline, same run. The
    baseline, 30-60 times slower than Y-Net, gets the same warm-up calls and `sampling_repeats` passes over the
    images. Give `warmup` at least one call per image: a first call on new shapes is slower."""
    main = load_predictor(model, device=device)
    models, baseline = {main.name: main}, None
    if sampling and isinstance(main, CascadePredictor):
        options = replace(main.cascade.options, angle="sampling")
        sampled = load_predictor(model, options, device)
        models[sampled.name] = sampled
        baseline = sampled.name
    for path in peers:
        peer = load_predictor(path, device=device)
        models[peer.name] = peer
    out = {
        "device": device,
        "threads": torch.get_num_threads(),
        # the cascade detector's region proposals and its second look's (evaluate.cascade.CascadeOptions)
        "proposals": (
            [main.cascade.options.proposals, main.cascade.options.second_look]
            if isinstance(main, CascadePredictor)
            else None
        ),
        # what the first look keeps per image before and after NMS (the bundle's own where the option is 0)
        "first_look": (
            first_look(main.cascade.bundle.config("detector"), main.cascade.options.proposals)
            if isinstance(main, CascadePredictor) and main.cascade.detector is not None
            else None
        ),
        "images": len(images),
        "repeats": repeats,
        "warmup": warmup,
        "models": {
            name: time_model(p, images, warmup, sampling_repeats if name == baseline else repeats)
            for name, p in models.items()
        },
    }
    if baseline is None:
        return out
    out["sampling_setup"] = {"model": baseline, "warmup": warmup, "repeats": sampling_repeats}
    own, sampled = out["models"][main.name]["stages"], out["models"][baseline]["stages"]
    if "ynet" in own and "ynet" in sampled:
        ynet, sampled_ms = own["ynet"]["median_ms"], sampled["ynet"]["median_ms"]
        ratio = sampled_ms / ynet if ynet else None
        out["ynet_vs_sampling"] = {"ynet_ms": ynet, "sampling_ms": sampled_ms, "ratio": ratio}
    return out
