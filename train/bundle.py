"""Bundles: trained networks as safetensors weights plus each network's config and input conventions.

A cascade bundle holds detector, ynet and qnet; a generative bundle holds one peer (ggcnn2 or grconvnet).
`bundle.json` names the networks; nothing is pickled, so a bundle loads without this repository's run folders.
Layout and keys: docs/train.md ("Bundles").
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import shutil
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from graspdata import __version__
from graspdata.atomic import temporary_path
from graspdata.errors import GraspDataError
from train import checkpoint
from train.config import RunConfig, build
from train.runs import RunDir
from train.tasks import task_class

FORMAT, VERSION, INDEX = "graspkit-bundle", 1, "bundle.json"
CASCADE = ("detector", "ynet", "qnet")
GENERATIVE = ("ggcnn2", "grconvnet")


class Bundle:
    """A bundle directory, read: its networks' configs, conventions and weights."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        index = self.path / INDEX
        try:
            data = json.loads(index.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise GraspDataError(
                f"not a model bundle (no {INDEX}); make one with grasp-train bundle", self.path
            ) from None
        except (OSError, ValueError) as exc:
            raise GraspDataError(f"unreadable bundle index ({exc})", index) from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise GraspDataError(f"not a model bundle (format is not {FORMAT!r})", index)
        if data.get("version") != VERSION:
            raise GraspDataError(
                f"bundle version {data.get('version')} is not supported (this graspkit reads {VERSION})",
                index,
            )
        self.kind: str = data.get("kind", "")
        self.networks: dict[str, dict[str, Any]] = data.get("networks", {})
        needed = CASCADE if self.kind == "cascade" else ()
        missing = [n for n in needed if n not in self.networks]
        if missing:
            raise GraspDataError(f"the cascade bundle lacks {', '.join(missing)}", index)

    def content_id(self) -> str:
        """sha256 (hex) of bundle.json and every network's weights file, in the index's order."""
        digest = hashlib.sha256((self.path / INDEX).read_bytes())
        for entry in self.networks.values():
            weights = self.path / entry["weights"]
            try:
                with weights.open("rb") as f:
                    for block in iter(lambda: f.read(1 << 20), b""):
                        digest.update(block)
            except OSError as exc:
                raise GraspDataError(f"cannot read weights ({exc.strerror or exc})", weights) from None
        return digest.hexdigest()

    def entry(self, name: str) -> dict[str, Any]:
        if name not in self.networks:
            raise GraspDataError(
                f"the bundle has no {name} network (it has {', '.join(self.networks)})", self.path
            )
        return self.networks[name]

    def training_warnings(self) -> dict[str, str]:
        """{network: "PATH: the training of its NET ended with: WARNING"} for each network whose training run
        ended with a warning (a collapsed peer: train.engine), in index order; the commands prefix their name."""
        found = {name: entry.get("summary", {}).get("warning") for name, entry in self.networks.items()}
        return {n: f"{self.path}: the training of its {n} ended with: {t}" for n, t in found.items() if t}

    @property
    def generative(self) -> str:
        """The peer network of a generative bundle."""
        (name,) = self.networks
        return name

    def config(self, name: str) -> RunConfig:
        entry = self.entry(name)
        try:
            return build(task_class(entry["net"]).Config, entry["config"], where=f"{name}: ")
        except GraspDataError as exc:
            raise GraspDataError(f"config from another version? {exc}", self.path / INDEX) from None

    def conventions(self, name: str) -> dict[str, Any]:
        return dict(self.entry(name).get("conventions", {}))

    def model(
        self,
        name: str,
        device: str | torch.device = "cpu",
        channels_last: bool = False,
        inference: dict[str, Any] | None = None,
    ) -> nn.Module:
        """The network `name`, weights loaded, in eval mode; `channels_last` for inference: the same outputs to
        float rounding, measured 1.2-2x faster on CPU for Y-Net, Q-Net and the peers (oneDNN), and the detector's
        stage 1.03-1.20x (its stem's max-pool alone 18x; bench/detector_layout.py). `inference` replaces config
        keys that no training step reads (the config's EVAL_ONLY: the detector's rpn_*_test)."""
        entry = self.entry(name)
        config = self.config(name)
        if inference:
            other = sorted(set(inference) - set(config.EVAL_ONLY))
            if other:
                raise ValueError(
                    f"{name}: {', '.join(other)} change what training made; only {config.EVAL_ONLY}"
                )
            config = dataclasses.replace(config, **inference)
        net = task_class(entry["net"])(config).model()
        weights = self.path / entry["weights"]
        try:
            state = load_file(weights)
        except (OSError, ValueError, RuntimeError) as exc:
            raise GraspDataError(f"unreadable weights ({exc})", weights) from None
        try:
            net.load_state_dict(state)
        except RuntimeError as exc:
            raise GraspDataError(
                f"weights do not fit the {entry['net']} config ({str(exc)[:120]}...)", weights
            ) from None
        net = net.to(device).eval()
        return net.to(memory_format=torch.channels_last) if channels_last else net


def _weights_of(
    run: RunDir, which: str, last: dict[str, Any]
) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """The model state and its provenance from a run's best (or its `last`, already read) checkpoint."""
    folder = run.checkpoints
    name = checkpoint.BEST if which == "best" and (folder / checkpoint.BEST).is_file() else checkpoint.LAST
    saved = last if name == checkpoint.LAST and last else checkpoint.load(folder / name)
    info = {"checkpoint": name.removesuffix(".pt"), "step": saved.get("step")}
    if "metric" in saved:
        info["metric"] = {saved["metric"]: saved["value"]}
    return saved["model"], info


def write_bundle(runs: dict[str, Path], out: Path, kind: str, which: str = "best") -> Path:
    """Bundle the named runs (network -> run directory) into `out`, atomically."""
    if out.exists():
        raise GraspDataError("already exists; choose another -o or remove it", out)
    tmp = temporary_path(out)
    tmp.mkdir(parents=True)
    try:
        networks = {name: _add(name, RunDir.open(path), tmp, which) for name, path in runs.items()}
        index = {
            "format": FORMAT,
            "version": VERSION,
            "kind": kind,
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "producer": f"graspkit {__version__}",
            "networks": networks,
        }
        (tmp / INDEX).write_text(json.dumps(index, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return out


def _add(name: str, run: RunDir, folder: Path, which: str) -> dict[str, Any]:
    record = run.record()
    if record["net"] != name:
        raise GraspDataError(f"this run trained {record['net']}, not {name}", run.path)
    net = record["net"]
    path = run.checkpoints / checkpoint.LAST
    last = checkpoint.load(path) if path.is_file() else {}
    state = last.get("state", {})
    if state.get("val_pending"):  # the state a resume goes on from (the summary may be older)
        step = state.get("step")
        raise GraspDataError(
            f"was stopped before its validation at step {step}; resume it (grasp-train {net} --resume "
            f"{run.path}) before bundling",
            run.path,
        )
    config = build(task_class(net).Config, record["config"])
    state, info = _weights_of(run, which, last)
    weights = f"{net}.safetensors"
    save_file({k: v.contiguous() for k, v in state.items()}, str(folder / weights), metadata={"net": net})
    conventions = {**task_class(net)(config).conventions(), **run.summary().get("conventions", {})}
    return {"net": net, "weights": weights, "config": config.to_dict(), "conventions": conventions,
            "run": str(run.path), "summary": run.summary(), **info}  # fmt: skip


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bundle", help="package trained runs as a model bundle (safetensors + configs)")
    for name in CASCADE:
        p.add_argument(f"--{name}", type=Path, metavar="RUN", help=f"run directory of the {name}")
    p.add_argument(
        "--generative", type=Path, metavar="RUN", help="run directory of a peer (ggcnn2, grconvnet)"
    )
    p.add_argument(
        "--checkpoint", choices=("best", "last"), default="best", help="which weights (default best)"
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="bundle directory to create")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    cascade = {n: getattr(args, n) for n in CASCADE if getattr(args, n)}
    if args.generative and cascade:
        raise GraspDataError("give either --generative or the cascade's --detector --ynet --qnet, not both")
    if args.generative:
        record = RunDir.open(args.generative).record()
        if record["net"] not in GENERATIVE:
            raise GraspDataError(
                f"--generative needs a run of {' or '.join(GENERATIVE)}, not {record['net']}"
            )
        out = write_bundle({record["net"]: args.generative}, args.output, "generative", args.checkpoint)
    else:
        missing = [f"--{n}" for n in CASCADE if n not in cascade]
        if missing:
            raise GraspDataError(f"a cascade bundle needs {', '.join(missing)} too (or --generative RUN)")
        out = write_bundle(cascade, args.output, "cascade", args.checkpoint)
    print(f"wrote bundle {out}")
    return 0
