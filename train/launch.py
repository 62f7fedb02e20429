"""Start or resume one training run: config, device, process group, run directory, data, trainer."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from graspdata.errors import GraspDataError
from train import checkpoint, distributed
from train.config import ConfigError, RunConfig, build
from train.data.overlap import check_disjoint
from train.data.sources import select
from train.engine import Trainer, lr_factor
from train.fingerprint import fingerprint
from train.initial import check_matches, initialise
from train.runs import RunDir
from train.tasks import task_class


def train(
    net: str,
    config: RunConfig | None,
    origin: str | None,
    out: Path,
    changes: dict[str, Any] | None = None,
    changeable: tuple[str, ...] = (),
) -> int:
    """Train `net` with `config` into a new run `out`; with config None, resume the run (or checkpoint) `out`."""
    saved = None
    if config is None:
        run, saved, config = _reopen(net, out, changes or {}, changeable)
    device = distributed.pick_device(config.device)
    dist = distributed.setup(device)
    try:
        _check_batch(config, dist.world)
        _threads(config, device)
        selection = select(
            config.data,
            config.split,
            config.val_data,
            config.val_split,
            extra=config.extra_data,
            val_fold=config.val_fold,
        )
        check_disjoint(selection, "test")
        if config.val_fold:  # val_fold=false validates on the training part by design (cross-validation)
            check_disjoint(selection)
        files = [fingerprint(f) for f in selection.files]
        if saved is not None:
            _check_files(run.record().get("data_files"), files)
        task = task_class(net)(config, selection)
        trainer = Trainer(task, device, dist)
        if saved is None:
            if config.init:
                check_matches(net, config.init, config)
                initialise(trainer.net, net, config.init)
            run = _create(out, net, config, origin or "", files, dist)
        else:
            trainer.resume(saved)
        if dist.main:
            extra = {"seed": config.seed, "device": str(device), "world_size": dist.world}
            run.write_env({**extra, "precision": trainer.precision})
        return trainer.fit(run)
    finally:
        distributed.cleanup(dist)


def _reopen(net: str, path: Path, changes: dict[str, Any], changeable: tuple[str, ...]):
    """The run, its last checkpoint and its config (with the changes a resume may make)."""
    ckpt = path if path.is_file() else path / "checkpoints" / checkpoint.LAST
    run = RunDir.open(ckpt.parent.parent)
    record = run.record()
    if record["net"] != net:
        raise GraspDataError(f"this run trains {record['net']}, not {net}", run.path)
    refused = sorted(set(changes) - set(changeable))
    if refused:
        raise ConfigError(
            f"--set {', '.join(refused)} cannot change on --resume (allowed: {', '.join(changeable)})"
        )
    config = build(task_class(net).Config, {**record["config"], **changes})
    saved = checkpoint.load(ckpt)
    if saved.get("net") != net:
        raise GraspDataError(f"checkpoint of {saved.get('net')}, not {net}", ckpt)
    _check_steps(build(task_class(net).Config, record["config"]), config, int(saved["step"]))
    return run, saved, config


def _check_steps(started: RunConfig, config: RunConfig, step: int) -> None:
    """A resume may change `steps` only beyond the checkpoint and where the learning rates of the steps done stay
    those of a run started with the new `steps` (constant schedules, or a cosine one still in its warm-up)."""
    if config.steps == started.steps:
        return
    if config.steps <= step:
        raise ConfigError(f"--set steps={config.steps}: the checkpoint is already at step {step}")
    if any(lr_factor(started, k) != lr_factor(config, k) for k in range(step + 1)):
        raise ConfigError(
            f"--set steps={config.steps} would change the learning rates of the {step} steps done (the "
            f"{config.scheduler} schedule ends at steps={started.steps}); start a new run with steps={config.steps}"
        )


def _check_files(started: list[dict[str, Any]] | None, files: list[dict[str, Any]]) -> None:
    """Refuse to resume on data other than the run's own: each file's size and content id as fingerprinted when
    the run started (a run recorded before fingerprints is not checked)."""
    if started is None:
        return
    if len(started) != len(files):
        raise GraspDataError(
            f"started on {len(started)} data files, resumed on {len(files)}; resume on the same files or start a "
            "new run",
            files[0]["path"] if files else None,
        )
    for before, now in zip(started, files, strict=True):
        if (before["size"], before["content_id"]) != (now["size"], now["content_id"]):
            where = "" if before["path"] == now["path"] else f" as {before['path']}"
            raise GraspDataError(
                f"not the data this run started with (now {now['size']} bytes, content id "
                f"{now['content_id'][:12]}; at the start{where} {before['size']} bytes, "
                f"{before['content_id'][:12]}); resume on the same files or start a new run",
                now["path"],
            )


def _create(
    out: Path, net: str, config: RunConfig, origin: str, files: list[dict[str, Any]], dist: distributed.Dist
) -> RunDir:
    """Rank 0 makes the run directory; the other ranks wait for it."""
    if dist.main:
        run = RunDir.create(out, net, config.to_dict(), origin, files)
    distributed.barrier(dist)
    return run if dist.main else RunDir.open(out)


def _check_batch(config: RunConfig, world: int) -> None:
    if config.batch_size % world:
        raise ConfigError(f"batch_size: {config.batch_size} is not divisible by the {world} processes")


def _threads(config: RunConfig, device: torch.device) -> None:
    if config.threads:
        torch.set_num_threads(config.threads)
    if config.deterministic:
        if device.type == "cuda":
            os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
        torch.use_deterministic_algorithms(True, warn_only=True)
