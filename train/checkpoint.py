"""Checkpoints: state dicts of model, optimizer, scheduler and AMP scaler, every RNG state and the step.

Never a pickled module: files load with `torch.load(weights_only=True)`. Writes are atomic (temporary name,
fsync, rename); the checkpoint before the newest is kept as `previous.pt`, so one corrupt file loses nothing.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from graspdata.atomic import fsync, temporary_path
from graspdata.errors import GraspDataError

LAST, PREVIOUS, BEST = "last.pt", "previous.pt", "best.pt"


def rng_state() -> dict[str, Any]:
    """Every global RNG state, in types `weights_only` loading accepts."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002 (third-party code may use it)
    version, internal, gauss = random.getstate()
    state = {
        "python": [version, list(internal), gauss],
        "numpy": [kind, torch.from_numpy(keys.astype(np.int64)), pos, has_gauss, cached],
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    kind, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))  # noqa: NPY002
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save(obj: dict[str, Any], folder: Path, name: str = LAST) -> Path:
    """Write `obj` atomically as folder/name; a previous `last.pt` becomes `previous.pt`."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    tmp = temporary_path(path)
    try:
        torch.save(obj, tmp)
        fsync(tmp)
        if name == LAST and path.exists():
            os.replace(path, folder / PREVIOUS)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    fsync(folder)
    return path


def load(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """A checkpoint; a missing or corrupt file is a one-line error that names the intact previous one."""
    if not path.is_file():
        raise GraspDataError("no checkpoint here (was the run started?)", path)
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # a truncated zip, a bad pickle opcode, a foreign file: all the same to the user
        previous = path.with_name(PREVIOUS)
        hint = f"; the previous checkpoint {previous} is intact: resume from it" if previous.is_file() else ""
        raise GraspDataError(f"corrupt checkpoint ({type(exc).__name__}){hint}", path) from None
