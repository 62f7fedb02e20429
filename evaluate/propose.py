"""Proposals for the annotator: a bundle's ranked grasps on samples of a unified file, as JSON lines.

The protocol (docs/annotate.md, "Model-assisted labelling"): the first line written is a header naming the
model by its content id; then every request line (a sample index) is answered by one record line, in order.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from typing import Any, TextIO

import numpy as np

from evaluate.models import Predictor
from evaluate.predict import sample_arrays
from graspdata import __version__
from graspdata.digest import sample_digest
from graspdata.format import GraspFile

PROTOCOL = 1
PRODUCER = (
    2  # the records' recipe (2: each object's alternatives up to --top); a change makes cached ones stale
)
CANDIDATES = 3  # raw candidates kept per detected object (their disagreement is part of the uncertainty)


def cache_key(model_id: str, top: int, options: dict[str, Any], image_size: tuple[int, int]) -> str:
    """sha256 (hex) of everything that changes a sample's proposals but the sample itself."""
    what = {"model": model_id, "top": top, "options": options, "producer": [__version__, PRODUCER],
            "image_size": list(image_size)}  # fmt: skip
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


def header(model_id: str, model: str, data: GraspFile, top: int, options: dict[str, Any]) -> dict[str, Any]:
    """The first line: what answers the requests, and the key its records carry."""
    size = tuple(int(v) for v in data.attrs["image_size"])
    return {"protocol": PROTOCOL, "model": model_id, "bundle": model, "data": str(data.path),
            "samples": len(data), "top": top, "options": options, "producer": [__version__, PRODUCER],
            "image_size": list(size), "key": cache_key(model_id, top, options, size)}  # fmt: skip


def _candidates(predictor: Predictor) -> list[list[list[float]]] | None:
    """The cascade's best raw candidates per detected object: (score, u, v, theta, opening); None for a peer."""
    cascade = getattr(predictor, "cascade", None)
    if cascade is None:
        return None
    return [[[float(c[0]), float(c[1]), float(c[2]), float(c[4]), float(c[5])] for c in per[:CANDIDATES]]
            for per in cascade.candidates]  # fmt: skip


def ranked_grasps(predictor: Predictor, arrays: dict[str, np.ndarray], top: int) -> list:
    """Up to `top` distinct grasps: each detected object's chosen grasp, then (for a cascade) the objects' other
    candidates, best Q x p first (Cascade.alternatives)."""
    grasps = predictor(arrays, top)
    cascade = getattr(predictor, "cascade", None)
    if cascade is None or len(grasps) >= top:
        return grasps
    return grasps + cascade.alternatives(grasps, top - len(grasps))


def propose(predictor: Predictor, data: GraspFile, i: int, top: int, first: dict) -> dict[str, Any]:
    """The record of sample i: ranked grasps (cx, cy, theta, opening, jaw, score), their finger check, and
    what the detector found (None where the method has no detector)."""
    grasps = ranked_grasps(predictor, sample_arrays(data, i), top)
    candidates = _candidates(predictor)
    rows = [[*(float(v) for v in g.params), float(np.float32(g.quality))] for g in grasps]
    return {
        "sample": i,
        "id": data.ids[i],
        "model": first["model"],
        "key": first["key"],
        "content": sample_digest(data.h5, i),
        "grasps": rows,
        "clear": [bool(g.extra.get("clear", True)) for g in grasps],
        "objects": None if candidates is None else len(candidates),
        "candidates": candidates,
    }


def _answer(predictor: Predictor, data: GraspFile, line: str, top: int, first: dict) -> dict | None:
    text = line.strip()
    if not text:
        return None
    try:
        i = int(text)
    except ValueError:
        return {"error": f"not a sample index: {text[:40]!r}"}
    if not 0 <= i < len(data):
        return {"sample": i, "error": f"no sample {i} (the file has {len(data)})"}
    try:
        return propose(predictor, data, i, top, first)
    except Exception as exc:  # one sample's failure is its answer; the next request is served
        return {"sample": i, "id": data.ids[i], "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}


def serve(
    predictor: Predictor, data: GraspFile, requests: Iterable[str], out: TextIO, first: dict, top: int
) -> int:
    """Write the header, then one record per request line until the requests end; the records written."""
    out.write(json.dumps(first) + "\n")
    out.flush()
    written = 0
    for line in requests:
        record = _answer(predictor, data, line, top, first)
        if record is not None:
            out.write(json.dumps(record) + "\n")
            out.flush()
            written += 1
    return written
