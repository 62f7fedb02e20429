"""Starting a run from another run's weights (the `init` key): a bundle, a run directory or a weights file.

Sim pretraining, then fine-tuning on real images, is `--set init=models/cascade` (a cascade bundle gives each of
its networks to the run of that network), `init=runs/qnet` (a run's best checkpoint, else its last) or
`init=weights.safetensors`. The weights must fit the network exactly; what does not fit is one line.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from safetensors.torch import load_file
from torch import Tensor, nn

from graspdata.errors import GraspDataError
from train import checkpoint
from train.models.weights import load_weights, read_state_dict
from train.runs import RunDir

KEEPS_BN = ("detector", "grconvnet")
"""The networks whose fine-tuning from `init` beside extra data keeps the init's BatchNorm statistics
(`freeze_bn`) in the demo and in `grasp-eval crossval`. With them moving, GR-ConvNet's quality map went flat;
the detector's fine-tuning lost less AP with them kept. Twenty scenes did not decide it for Y-Net and Q-Net, and
GG-CNN2 has no BatchNorm (docs/train.md, "Fine-tuning and BatchNorm")."""


MUST_MATCH = {"qnet": {"opening_ref": "crop"}, "detector": {"input": "rgb", "mask_head": "standard"}}
"""Config keys whose value a run must share with its init (what a weight means: the unit of Q-Net's opening
channel, the detector's input channels and mask branch), each with the value that a source recorded before the
key existed had."""


def check_matches(net: str, source: str | Path, config: Any) -> None:
    """Refuse, in one line, an init whose run or bundle recorded another value of a MUST_MATCH key (a bare
    weights file records none and is not checked)."""
    recorded = _recorded(net, Path(source))
    for key, before in MUST_MATCH.get(net, {}).items():
        theirs, ours = recorded.get(key, before), getattr(config, key)
        if recorded and theirs != ours:
            raise GraspDataError(
                f"init: trained with {key}={theirs}, this run has {key}={ours}; set {key}={theirs} or start "
                "from another run",
                source,
            )


def _recorded(net: str, path: Path) -> dict[str, Any]:
    """The config a run recorded, or a bundle's conventions for `net` ({} for a weights file)."""
    if (path / "bundle.json").is_file():
        return dict((_bundle_entry(net, path)[1] or {}).get("conventions", {}))
    if (path / "config.yaml").is_file():
        record = RunDir.open(path).record()
        return dict(record["config"]) if record["net"] == net else {}  # another's: initial_state says so
    return {}


def initial_state(net: str, source: str | Path) -> dict[str, Tensor]:
    """The `net` weights that `source` holds."""
    path = Path(source)
    if (path / "bundle.json").is_file():
        return _from_bundle(net, path)
    if (path / "config.yaml").is_file():
        return _from_run(net, RunDir.open(path))
    if path.is_file():
        return read_state_dict(path)
    raise GraspDataError("init: neither a bundle, a run directory nor a weights file", path)


SHAPE_HINTS = {  # what sizes a network's weights, for an init of other shapes
    "detector": "set this run's backbone_width, fpn_channels, box_head_width, mask_head_channels, input and "
    "mask_head to the init's (older presets: backbone_width=0)"
}


def initialise(model: nn.Module, net: str, source: str | Path) -> None:
    """Load the `net` weights of `source` into `model` (strictly); a detector whose shapes differ is told which
    keys size them (the presets' backbone_width is 32 since the half-width ResNet-18, 0 before)."""
    load_weights(model, initial_state(net, source), source, shape_hint=SHAPE_HINTS.get(net, ""))


def _bundle_entry(net: str, path: Path) -> tuple[list[str], dict[str, Any] | None]:
    """The names of a bundle's networks, and the entry of `net` among them (None without one)."""
    networks = json.loads((path / "bundle.json").read_text(encoding="utf-8")).get("networks", {})
    return list(networks), next(
        (e for name, e in networks.items() if name == net or e.get("net") == net), None
    )


def _from_bundle(net: str, path: Path) -> dict[str, Tensor]:
    networks, entry = _bundle_entry(net, path)
    if entry is None:
        raise GraspDataError(f"init: the bundle has no {net} network (it has {', '.join(networks)})", path)
    try:
        return load_file(path / entry["weights"])
    except (OSError, ValueError, RuntimeError) as exc:
        raise GraspDataError(f"init: unreadable weights ({exc})", path / entry["weights"]) from None


def _from_run(net: str, run: RunDir) -> dict[str, Tensor]:
    trained = run.record()["net"]
    if trained != net:
        raise GraspDataError(f"init: this run trained {trained}, not {net}", run.path)
    best = run.checkpoints / checkpoint.BEST
    chosen = best if best.is_file() else run.checkpoints / checkpoint.LAST
    if not chosen.is_file():
        raise GraspDataError("init: the run has no checkpoint yet", run.path)
    return checkpoint.load(chosen)["model"]
