"""`grasp-train score --model BUNDLE [--net NAME,...] --data FILE ... [--split NAME/PART] [-o SCORE.json]`: each
bundled network's own validation metrics, with the baselines its validation computes on the same samples, on
samples that no decision used (a test fold).

A run's best validation value chose its checkpoint (`keep_best`), so it is a selection figure. This command
gives the test figure beside it: the same code (train.engine.validation_values), the same config (its
`val_limit` included) and the bundle's weights, on other samples. Scored on the run's own validation part it
repeats the run's best validation row exactly (tests/train/test_score.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import torch

from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from train.bundle import Bundle
from train.data.sampler import fixed_batches
from train.data.sources import scoring
from train.distributed import pick_device
from train.engine import validation_values
from train.tasks import task_class

FORMAT, VERSION = "graspkit-netscore", 1


def score_network(
    bundle: Bundle, name: str, data: list[str], split: str, device: torch.device
) -> dict[str, Any]:
    """Network `name` of the bundle on the part `split` of `data` (every sample when empty): its validation
    metrics, the items they counted, and the selection figure its bundle records (none from a last checkpoint)."""
    entry, config = bundle.entry(name), bundle.config(name)
    task = task_class(entry["net"])(config, scoring(data, split))
    _, items = task.datasets()
    if len(items) == 0:
        raise GraspDataError(f"{name}: nothing to score in {split or 'these files'} (no labelled item)")
    if config.threads:
        torch.set_num_threads(config.threads)  # the run's own: the threads change a sum's last digits
    model = bundle.model(name, device, channels_last=config.channels_last)
    # validated as the run validated: float16 on CUDA with amp, else float32
    amp = device.type == "cuda" and config.amp
    autocast = torch.autocast(device.type, dtype=torch.float16, enabled=amp)
    values = validation_values(task, model, items, config, device, autocast)
    chosen = entry.get("metric") or {}
    metric = next(iter(chosen), config.best_metric or task.best[0])
    validated = (entry.get("summary") or {}).get("data", {})
    return {
        "net": entry["net"],
        "run": entry.get("run"),
        "items": sum(len(b) for b in fixed_batches(len(items), config.batch_size, config.val_limit)),
        "available": len(items),
        "device": str(device),
        "precision": "float16" if amp else "float32",
        "metrics": values,
        "selection": {"metric": metric, "value": chosen.get(metric), "checkpoint": entry.get("checkpoint"),
                      "step": entry.get("step"), "files": validated.get("files"), "split": validated.get("split")},
    }  # fmt: skip


def score(model: Path, nets: list[str], data: list[str], split: str, device: str = "cpu") -> dict[str, Any]:
    """The score record of every named network (all of the bundle's when `nets` is empty)."""
    if split and "/" not in split:
        raise GraspDataError(f"--split: name the part to score, {split}/PART (e.g. image-2fold-seed0/fold1)")
    bundle = Bundle(model)
    names = nets or list(bundle.networks)
    for name in names:
        bundle.entry(name)  # an unknown name is one line before anything is scored
    for name, line in bundle.training_warnings().items():
        if name in names:
            print(f"grasp-train: warning: {line}", file=sys.stderr)
    where = pick_device(device)
    return {
        "format": FORMAT,
        "version": VERSION,
        "bundle": str(Path(model).resolve()),
        "data": [str(Path(d).resolve()) if Path(d).exists() else str(d) for d in data],
        "split": split,
        "networks": {name: score_network(bundle, name, data, split, where) for name in names},
    }


def table(record: dict[str, Any]) -> str:
    """One line per network and metric: the test value, and the selection figure of its best metric."""
    lines = [f"{record['bundle']} on {record['split'] or 'every sample'} of {', '.join(record['data'])}"]
    for name, r in record["networks"].items():
        chosen = r["selection"]
        how = (
            f"chosen by {chosen['metric']} = {chosen['value']}"
            if chosen["value"] is not None
            else "no selection"
        )
        lines.append(
            f"  {name} ({r['items']} of {r['available']} items; {chosen['checkpoint']} checkpoint, {how})"
        )
        lines += [f"    {metric:<16} {value:.4f}" for metric, value in r["metrics"].items()]
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("score", help="a bundle's networks scored by their own validation on other samples")
    p.add_argument("--model", type=Path, required=True, help="model bundle (grasp-train bundle)")
    p.add_argument("--net", default="", help="comma-separated networks of the bundle (default: all)")
    p.add_argument(
        "--data", nargs="+", required=True, metavar="FILE_OR_NAME", help="unified files to score on"
    )
    p.add_argument("--split", default="", help="the part to score, NAME/PART (default: every sample)")
    p.add_argument(
        "--device", choices=("auto", "cpu", "cuda"), default="cpu", help="torch device (default cpu)"
    )
    p.add_argument("-o", "--output", type=Path, help="write the record as JSON here")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    record = score(args.model, [n for n in args.net.split(",") if n], args.data, args.split, args.device)
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_text(args.output, json.dumps(record, indent=2) + "\n")
    print(table(record))
    return 0
