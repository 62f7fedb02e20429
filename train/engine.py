"""The training loop shared by every network: steps, logging, validation, checkpoints, resume, DDP, AMP.

Schedules are in optimiser steps. Data order and augmentation are functions of (seed, step) (train.data.sampler),
and every RNG state is checkpointed, so a run reproduces byte for byte on the CPU and a resumed run continues
exactly where the checkpoint left it. Ctrl-C finishes the current step, writes a checkpoint and stops (a
validation due then is done first on resume).
"""

from __future__ import annotations

import contextlib
import math
import signal
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.modules.batchnorm import _BatchNorm
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader
from tqdm import tqdm

from graspdata import interrupts
from graspdata.errors import GraspDataError
from train import checkpoint, distributed, precision
from train.config import RunConfig
from train.data.sampler import StepBatches, fixed_batches
from train.models.syncbn import convert_sync_batchnorm
from train.runs import METRICS, TIMING_COLUMNS, TIMINGS, Board, CsvLog, RunDir
from train.tasks.base import Task

EXIT_INTERRUPTED = 130


class TrainingStopped(GraspDataError):
    """The run cannot go on (a non-finite loss); its last good checkpoint is kept."""

    exit_code = 1


@dataclass
class State:
    """What the loop carries from step to step (all of it checkpointed)."""

    step: int = 0
    best: float | None = None
    best_step: int = -1
    stale: int = 0
    sums: dict[str, float] = field(default_factory=dict)
    count: int = 0
    last_val: dict[str, float] = field(default_factory=dict)
    last_train: dict[str, float] = field(default_factory=dict)  # the last logged training means
    val_pending: bool = False  # a Ctrl-C put off the validation due at `step`: the resumed run does it first

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def optimizer_for(config, params) -> torch.optim.Optimizer:
    if config.optimizer == "sgd":
        return torch.optim.SGD(params, lr=config.lr, momentum=0.9, weight_decay=config.weight_decay)
    cls = torch.optim.AdamW if config.optimizer == "adamw" else torch.optim.Adam
    return cls(params, lr=config.lr, weight_decay=config.weight_decay)


def lr_factor(config: RunConfig, step: int) -> float:
    """The learning rate of optimiser step `step` (0-based) as a fraction of `lr`: linear warm-up over warmup_steps,
    then constant or cosine decay to zero at `steps`."""
    warm, total = config.warmup_steps, config.steps
    if step < warm:
        return (step + 1) / warm
    if config.scheduler != "cosine":
        return 1.0
    return 0.5 * (1 + math.cos(math.pi * min(step - warm, total - warm) / max(total - warm, 1)))


def scheduler_for(config: RunConfig, optimizer: torch.optim.Optimizer) -> torch.optim.lr_scheduler.LambdaLR:
    """The schedule of `lr_factor`, stepped once per optimiser step."""
    return torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: lr_factor(config, step))


def _ignore_sigint(_: int) -> None:
    """DataLoader workers leave Ctrl-C to the main process, which checkpoints before it stops."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def validation_values(
    task: Task,
    model: nn.Module,
    dataset: Any,
    config: RunConfig,
    device: torch.device,
    autocast: Any = None,
) -> dict[str, float]:
    """The task's validation metrics of `model` (put in eval mode, no gradients) over `dataset`: the first
    `val_limit` items of an even spread, in fixed batches. The loader draws its seeds from its own generator,
    never from the global RNG that training reads (the detector's box sampling), so validating leaves the
    training unchanged and `grasp-train score` repeats a run's validation exactly."""
    batches = fixed_batches(len(dataset), config.batch_size, config.val_limit)
    loader = DataLoader(
        dataset,
        batch_sampler=batches,
        num_workers=config.workers,
        collate_fn=task.collate,
        worker_init_fn=_ignore_sigint if config.workers else None,
        generator=torch.Generator().manual_seed(config.seed),
    )
    model.eval()
    with torch.no_grad(), autocast or contextlib.nullcontext():
        return task.validate(model, loader, device)


class Trainer:
    """Runs one task to `config.steps`, from scratch or from a checkpoint, into a run directory."""

    def __init__(self, task: Task, device: torch.device, dist: distributed.Dist):
        self.task, self.device, self.dist = task, device, dist
        self.run: RunDir | None = None
        self.config = task.config
        self.amp = device.type == "cuda" and self.config.amp
        auto = self.config.cpu_amp == "auto"
        self.cpu_amp = device.type == "cpu" and (precision.native_bfloat16() if auto else self.config.cpu_amp)
        torch.manual_seed(self.config.seed)
        self.model = task.model()
        if self.config.sync_bn and dist.active:
            self.model = convert_sync_batchnorm(self.model, device)
        self.model.to(device)
        if self.config.channels_last:
            self.model.to(memory_format=torch.channels_last)
        self.optimizer = optimizer_for(self.config, [p for p in self.model.parameters() if p.requires_grad])
        self.scheduler = scheduler_for(self.config, self.optimizer)
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.amp)
        self.state = State()
        self.metric, self.mode = self.config.best_metric or task.best[0], task.best[1]
        if self.metric not in task.val_metrics:
            raise GraspDataError(f"best_metric {self.metric!r} is not one of {', '.join(task.val_metrics)}")
        self.train_set, self.val_set = task.datasets()
        self._stop = False

    @property
    def precision(self) -> str:
        """The autocast dtype of the training steps: float16 (CUDA, `amp`), bfloat16 (CPU, `cpu_amp`) or float32."""
        return "float16" if self.amp else "bfloat16" if self.cpu_amp else "float32"

    @property
    def net(self) -> nn.Module:
        """The model without its DDP wrapper."""
        return self.model.module if isinstance(self.model, DistributedDataParallel) else self.model

    def resume(self, saved: dict[str, Any]) -> None:
        self.net.load_state_dict(saved["model"])
        self.optimizer.load_state_dict(saved["optimizer"])
        self.scheduler.load_state_dict(saved["scheduler"])
        self.scaler.load_state_dict(saved["scaler"])
        self.state = State(**saved["state"])
        checkpoint.set_rng_state(saved["rng"])

    def fit(self, run: RunDir) -> int:
        """Train to the configured step count in `run`; returns the exit code (0, or 130 after Ctrl-C)."""
        self.run = run
        if self.dist.active:
            self.model = DistributedDataParallel(self.model, find_unused_parameters=False)
        columns = ("step", "epoch", "phase", "lr", *self.task.train_metrics, *self.task.val_metrics)
        logs = self._logs(columns)
        self.board = Board(run.path / "tb") if self.dist.main else None
        previous = signal.signal(signal.SIGINT, self._request_stop)
        relay = interrupts.RELAY
        previous_relay = signal.signal(relay, self._relayed) if relay is not None else None
        try:
            return self._loop(*logs)
        finally:
            for log in (*logs, self.board):
                if log is not None:
                    log.close()
            signal.signal(
                signal.SIGINT, previous
            )  # last: a Ctrl-C while the logs close stops nothing half-way
            if relay is not None:
                signal.signal(relay, previous_relay)

    def _logs(self, columns) -> tuple[CsvLog | None, CsvLog | None]:
        if not self.dist.main:
            return None, None
        keep = self.state.step if self.state.step else None
        redone = "val" if self.state.val_pending else None  # a row of it may have been written before a crash
        metrics = CsvLog(self.run.path / METRICS, columns, keep_until=keep, redone=redone)
        timings = CsvLog(self.run.path / TIMINGS, TIMING_COLUMNS, keep_until=keep)
        return metrics, timings

    def _request_stop(self, signum, frame) -> None:
        """Ctrl-C: stop after this step with a checkpoint; a second one at once."""
        if self._stop:
            raise KeyboardInterrupt
        self._stop = True
        interrupts.TAKEN.take()

    def _relayed(self, signum, frame) -> None:
        """A parent's Ctrl-C passed on (graspdata.interrupts): the first Ctrl-C, unless one was taken already."""
        if interrupts.TAKEN.take():
            self._stop = True

    def _extra_items(self) -> np.ndarray | None:
        """The training items that come from extra_data files (the sampler's second group), if any."""
        selection = self.task.selection
        rows = getattr(self.train_set, "rows", None)
        if selection is None or not selection.extra or rows is None:
            return None
        return np.flatnonzero(np.asarray(rows)[:, 0] >= len(selection.files) - selection.extra)

    def _loader(self) -> DataLoader:
        c = self.config
        per_rank = c.batch_size // self.dist.world
        sampler = StepBatches(
            len(self.train_set),
            c.batch_size,
            c.seed,
            c.steps,
            self.state.step,
            self.dist.rank,
            self.dist.world,
            extra=self._extra_items(),
            share=c.extra_share,
        )
        assert per_rank * self.dist.world == c.batch_size
        return DataLoader(
            self.train_set,
            batch_sampler=sampler,
            num_workers=c.workers,
            collate_fn=self.task.collate,
            worker_init_fn=_ignore_sigint if c.workers else None,
            generator=torch.Generator().manual_seed(c.seed),
            pin_memory=self.device.type == "cuda",
            persistent_workers=False,
        )

    def _loop(self, metrics: CsvLog | None, timings: CsvLog | None) -> int:
        c, s = self.config, self.state
        bar = tqdm(total=c.steps, initial=s.step, desc=f"train {self.task.name}", disable=not self.dist.main)
        clock = _Clock(s.step)
        self._train_mode()
        stop = self._pending_validation(metrics)
        for batch in () if stop else clock.wrap(self._loader()):
            values = self._step(batch)
            s.step += 1
            bar.update(1)
            self._accumulate(values)
            if s.step % c.log_every == 0 or s.step == c.steps:
                row = self._train_row()
                s.last_train = {k: row[k] for k in self.task.train_metrics if k in row}
                bar.set_postfix(loss=f"{row['loss']:.4g}")
                self._write(metrics, row)
                self._write(timings, clock.row(s.step, c.batch_size))
                if self.board is not None:
                    self.board.write(row)
            stop = self._after_step(metrics)
            if stop or (c.checkpoint_every and s.step % c.checkpoint_every == 0) or s.step == c.steps:
                self._save()
            if stop:
                break
        bar.close()
        self._finish()
        if self._stop:
            print(
                f"grasp-train: interrupted at step {s.step}; resume with --resume {self.run.path}", flush=True
            )
            return EXIT_INTERRUPTED
        return 0

    def _step(self, batch: Any) -> dict[str, float]:
        c = self.config
        with self._autocast():
            loss, values = self.task.loss(self.model, batch, self.device)
        finite = distributed.all_true(self.dist, bool(torch.isfinite(loss.detach()).item()), self.device)
        if not finite:
            self._non_finite(values)
        self.scaler.scale(loss).backward()
        if c.grad_clip > 0:
            self.scaler.unscale_(self.optimizer)
            nn.utils.clip_grad_norm_(self.model.parameters(), c.grad_clip)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        self.optimizer.zero_grad(set_to_none=True)
        self.scheduler.step()
        return {"loss": float(loss.detach()), **values}

    def _autocast(self, training: bool = True) -> torch.autocast:
        """float16 on CUDA (`amp`, with the GradScaler); bfloat16 for training steps on the CPU (`cpu_amp` true, or
        auto on a CPU with native bfloat16; no scaler needed), whose validation stays float32 like the bundle's
        inference."""
        if training and self.cpu_amp:
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return torch.autocast(self.device.type, dtype=torch.float16, enabled=self.amp)

    def _non_finite(self, values: dict[str, float]) -> None:
        last = self.run.checkpoints / checkpoint.LAST
        kept = f"the last good checkpoint is {last}" if last.is_file() else "no checkpoint was written yet"
        raise TrainingStopped(
            f"step {self.state.step + 1}: the loss is not finite ({values}); stopped, {kept}", self.run.path
        )

    def _accumulate(self, values: dict[str, float]) -> None:
        s = self.state
        for key, value in values.items():
            s.sums[key] = s.sums.get(key, 0.0) + value
        s.count += 1

    def _train_row(self) -> dict[str, Any]:
        s = self.state
        means = distributed.mean(self.dist, {k: v / s.count for k, v in s.sums.items()}, self.device)
        s.sums, s.count = {}, 0
        return {**self._where("train"), "lr": self.scheduler.get_last_lr()[0], **means}

    def _where(self, phase: str) -> dict[str, Any]:
        epoch = self.state.step * self.config.batch_size / len(self.train_set)
        return {"step": self.state.step, "epoch": epoch, "phase": phase}

    def _write(self, log: CsvLog | None, row: dict[str, Any]) -> None:
        if log is not None:
            log.write(row)

    def _stop_requested(self, early: bool = False) -> bool:
        """Whether rank 0 had a Ctrl-C (or, with `early`, its early stopping says stop), on every rank."""
        return distributed.broadcast_flag(self.dist, self._stop or early, self.device)

    def _after_step(self, metrics: CsvLog | None) -> bool:
        """Whether to stop after this step: on Ctrl-C, or when early stopping says so. A Ctrl-C that came before
        a validation due at this step puts that validation off to the resumed run, so that the checkpoint comes at
        once (a parent waits a grace of 30 s, less than a detector's validation can take)."""
        c, s = self.config, self.state
        requested = self._stop_requested()
        if s.step % c.val_every and s.step != c.steps:
            return requested
        if requested:
            s.val_pending = True
            return True
        return self._stop_requested(self._validate_now(metrics))

    def _pending_validation(self, metrics: CsvLog | None) -> bool:
        """The validation a Ctrl-C put off, done first on resume and checkpointed (a run at its last step takes no
        more); returns whether to stop."""
        if not self.state.val_pending:
            return False
        self.state.val_pending = False
        stop = self._stop_requested(self._validate_now(metrics))
        self._save()
        return stop

    def _validate_now(self, metrics: CsvLog | None) -> bool:
        """Validate, log and track the best; returns whether early stopping says to stop."""
        c, s = self.config, self.state
        if self.dist.main:
            values = self.validate()
            s.last_val = values
            row = {**self._where("val"), **values}
            self._write(metrics, row)
            self.board.write(row)
            self._track_best(values[self.metric])
        distributed.barrier(self.dist)
        return bool(c.early_stop) and s.stale >= c.early_stop

    def validate(self) -> dict[str, float]:
        """The task's validation metrics (validation_values), the model back in training mode after."""
        values = validation_values(
            self.task, self.net, self.val_set, self.config, self.device, self._autocast(training=False)
        )
        self._train_mode()
        return values

    def _train_mode(self) -> None:
        """Training mode; with `freeze_bn` every BatchNorm layer stays in eval mode: it normalises with, and keeps,
        the running statistics of the weights the run started from, while its scale and shift still learn."""
        self.model.train()
        if self.config.freeze_bn:
            for module in self.model.modules():
                if isinstance(module, _BatchNorm):
                    module.eval()

    def _track_best(self, value: float) -> None:
        s = self.state
        better = s.best is None or (value > s.best if self.mode == "max" else value < s.best)
        if not better:
            s.stale += 1
            return
        s.best, s.best_step, s.stale = float(value), s.step, 0
        if self.config.keep_best:
            payload = {"net": self.task.name, "step": s.step, "metric": self.metric, "value": float(value)}
            checkpoint.save(
                {**payload, "model": self.net.state_dict()}, self.run.checkpoints, checkpoint.BEST
            )

    def _save(self) -> None:
        if not self.dist.main:
            return
        checkpoint.save(
            {
                "net": self.task.name,
                "step": self.state.step,
                "model": self.net.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(),
                "scaler": self.scaler.state_dict(),
                "state": self.state.to_dict(),
                "rng": checkpoint.rng_state(),
            },
            self.run.checkpoints,
        )

    def _finish(self) -> None:
        if not self.dist.main:
            return
        s = self.state
        warning = self.task.warning(s.last_train) if s.last_train else None
        if warning:
            print(f"grasp-train: warning: {self.task.name}: {warning}", flush=True)
        self.run.write_summary(
            {
                "warning": warning,
                "net": self.task.name,
                "step": s.step,
                "steps": self.config.steps,
                "val_pending": s.val_pending,
                "best_metric": self.metric,
                "best_value": s.best,
                "best_step": s.best_step,
                "last_val": s.last_val,
                "data": self._data_record(),
                "conventions": self.task.conventions(),
            }
        )

    def _data_record(self) -> dict[str, Any]:
        """What the network was trained on: files, split, image sizes, depth kinds (copied into bundles)."""
        files = self.task.selection.files if self.task.selection else []
        return {
            "files": [str(f.path) for f in files],
            "split": self.task.selection.split if self.task.selection else "",
            "image_sizes": sorted({tuple(f.image_size) for f in files}),
            "depth_kinds": sorted({f.attrs.get("depth_kind", "") for f in files}),
            "train_items": len(self.train_set),
            "val_items": len(self.val_set),
        }


class _Clock:
    """Wall-clock of steps and of the time spent waiting for data (for timings.csv only)."""

    def __init__(self, step: int):
        self.start = self.mark = time.perf_counter()
        self.step_mark, self.wait = step, 0.0

    def wrap(self, loader: DataLoader):
        it = iter(loader)
        while True:
            t0 = time.perf_counter()
            try:
                batch = next(it)
            except StopIteration:
                return
            self.wait += time.perf_counter() - t0
            yield batch

    def row(self, step: int, batch_size: int) -> dict[str, Any]:
        now = time.perf_counter()
        span, steps = now - self.mark, step - self.step_mark
        row = {
            "step": step,
            "elapsed_s": now - self.start,
            "steps_per_s": steps / span if span else None,
            "samples_per_s": steps * batch_size / span if span else None,
            "data_fraction": self.wait / span if span else None,
        }
        self.mark, self.step_mark, self.wait = now, step, 0.0
        return row
