"""Summary of a unified grasp file: counts, attributes, splits, warnings and storage per sample."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from graspdata.format import CORE_ATTRS, GraspFile, mask_method
from graspdata.provenance import file_origins

NOTE_PREFIX = "note: "  # /log lines that record a fact (e.g. a camera fit's error), not a problem


def file_info(path: str | Path) -> dict[str, Any]:
    """The facts `graspdata info` reports, as a JSON-ready dict."""
    with GraspFile(path) as f:
        h5 = f.h5
        n = len(f)
        positive = h5["grasps/positive"][:]
        log = f.log()
        size = os.path.getsize(f.path)
        attrs = f.attrs
        return {
            "path": str(f.path),
            "format_version": attrs["format_version"],
            "created": attrs.get("created"),
            "producer": attrs.get("producer"),
            "num_samples": n,
            "num_grasps": int(positive.size),
            "num_positive": int(np.count_nonzero(positive)),
            "num_objects": len(set(h5["samples/object_id"][:].tolist()) - {b""}),
            "image_size": list(f.image_size),
            "depth_kind": attrs["depth_kind"],
            "quality_mode": attrs["quality_mode"],
            "instance_mask_method": mask_method(f),
            "sources": attrs["sources"],
            "splits": {
                name: {part: len(idx) for part, idx in parts.items()} for name, parts in f.splits().items()
            },
            "warnings": sum(not line.startswith(NOTE_PREFIX) for line in log),
            "notes": sum(line.startswith(NOTE_PREFIX) for line in log),
            "file_bytes": size,
            "bytes_per_sample": round(size / n) if n else 0,
            "stored_bytes_per_sample": _storage(h5, n),
            "extra_attrs": {k: v for k, v in attrs.items() if k not in CORE_ATTRS},
            "label_origins": file_origins(h5),
        }


def _storage(h5: h5py.File, n: int) -> dict[str, int]:
    """Compressed bytes per sample of each /samples dataset and of all /grasps arrays together."""
    out = {name: ds.id.get_storage_size() // max(n, 1) for name, ds in h5["samples"].items()}
    out["grasps"] = sum(ds.id.get_storage_size() for ds in h5["grasps"].values()) // max(n, 1)
    return out


def format_info(info: dict[str, Any]) -> str:
    """Human-readable rendering of `file_info`."""
    h, w = info["image_size"]
    lines = [
        f"{info['path']}  (graspdata format v{info['format_version']}, {info['producer']}, {info['created']})",
        f"  samples {info['num_samples']}   grasps {info['num_grasps']} ({info['num_positive']} positive)"
        f"   objects {info['num_objects']}",
        f"  image {h}x{w}   depth {info['depth_kind']}   quality {info['quality_mode']}"
        f"   instance masks {info['instance_mask_method']}",
        f"  warnings {info['warnings']}, notes {info['notes']} (see /log)",
        f"  size {info['file_bytes'] / 1e6:.2f} MB, {info['bytes_per_sample'] / 1e3:.1f} kB per sample",
        "  per sample: "
        + ", ".join(f"{k} {v / 1e3:.1f} kB" for k, v in info["stored_bytes_per_sample"].items()),
    ]
    for source in info["sources"]:
        lines.append(f"  source {source.get('kind')}: {source.get('root')}  {source.get('options', {})}")
    for name, parts in info["splits"].items():
        lines.append(f"  split {name}: " + ", ".join(f"{p} {c}" for p, c in parts.items()))
    origins = info.get("label_origins")
    if origins is not None:
        lines.append(_origins_line(origins))
    for key, value in info["extra_attrs"].items():
        lines.append(f"  {key}: {value}")
    return "\n".join(lines)


def _origins_line(o: dict[str, Any]) -> str:
    """Labels made in the annotator, by origin (graspdata.provenance)."""
    models = ", ".join(m[:12] for m in o["models"]) or "none"
    return (
        f"  labels made in the annotator: {o['accepted']} accepted proposals, {o['edited']} edited proposals, "
        f"{o['by_hand']} by hand; {o['rejected']} proposals marked negative (models {models})"
    )
