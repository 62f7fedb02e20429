"""Loading a state dict a user has (safetensors or a torch file, never a pickled module) into a network."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import torch
from safetensors.torch import load_file
from torch import Tensor, nn

from graspdata.errors import GraspDataError


def read_state_dict(path: str | Path) -> dict[str, Tensor]:
    """Tensors by name from a .safetensors file or a torch file read with weights_only=True.

    A training checkpoint (a dict with a "model" state dict) gives its model's weights.
    """
    path = Path(path)
    try:
        state = (
            load_file(path) if path.suffix == ".safetensors" else torch.load(path, "cpu", weights_only=True)
        )
    except Exception as exc:  # whatever a user's file does wrong is one line, not a traceback
        raise GraspDataError(f"cannot read weights: {_first_line(exc)}", path) from None
    if isinstance(state, Mapping) and isinstance(state.get("model"), Mapping):
        state = state["model"]
    if not isinstance(state, Mapping) or not all(isinstance(v, Tensor) for v in state.values()):
        raise GraspDataError("not a state dict (names -> tensors)", path)
    return dict(state)


def load_weights(
    model: nn.Module,
    state: Mapping[str, Tensor],
    source: str | Path,
    missing_ok: Iterable[str] = (),
    shape_hint: str = "",
) -> None:
    """Load `state` into `model` strictly, or raise one line saying what does not fit (and, where shapes differ,
    `shape_hint`: what to set).

    Keys starting with a prefix in `missing_ok` and BatchNorm's num_batches_tracked may be absent.
    """
    own = model.state_dict()
    prefixes = tuple(missing_ok)
    missing = [
        k for k in own if k not in state and not (k.startswith(prefixes) or k.endswith("num_batches_tracked"))
    ]
    unexpected = sorted((k for k in state if k not in own), key=lambda k: k.endswith("num_batches_tracked"))
    shaped = [k for k in state if k in own and state[k].shape != own[k].shape]
    if missing or unexpected or shaped:
        raise GraspDataError(
            f"weights do not fit the {type(model).__name__}: {_few(missing)} missing, {_few(unexpected)} unexpected,"
            f" {_few([f'{k} {tuple(state[k].shape)} != {tuple(own[k].shape)}' for k in shaped])} of another shape"
            + (f"; {shape_hint}" if shaped and shape_hint else ""),
            source,
        )
    model.load_state_dict(state, strict=False)


def _few(items: list[str]) -> str:
    """'3 (a, b, ...)': a count and the first two items."""
    if not items:
        return "0"
    more = ", ..." if len(items) > 2 else ""
    return f"{len(items)} ({', '.join(items[:2])}{more})"


def _first_line(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
