"""The run directory: resolved config, environment, metrics.csv, timings.csv, checkpoints (docs/train.md).

metrics.csv holds only what a run computes (no wall-clock values), so the same config and seed give the same
file byte for byte on the CPU; timings go to timings.csv.
"""

from __future__ import annotations

import csv
import io
import json
import platform
import subprocess
import sys
from collections.abc import Iterable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

import graspdata
from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.threads import blas_threads
from train.precision import cpu_record

CONFIG, ENV, METRICS, TIMINGS, SUMMARY = (
    "config.yaml",
    "env.json",
    "metrics.csv",
    "timings.csv",
    "summary.json",
)
TIMING_COLUMNS = ("step", "elapsed_s", "steps_per_s", "samples_per_s", "data_fraction")


def fmt(value: Any) -> str:
    """One CSV cell: numbers with 6 significant digits, empty for None."""
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        return f"{float(value):.6g}"
    return str(value)


class RunDir:
    """A run's folder. `create` refuses a folder that already holds a run; `open` reopens one to resume."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.checkpoints = self.path / "checkpoints"

    @classmethod
    def create(
        cls, path: Path, net: str, config: dict[str, Any], origin: str, data_files: list[dict[str, Any]]
    ) -> RunDir:
        """A new run folder holding config.yaml: {net, origin, config, data_files (the files' fingerprints)}."""
        path = Path(path)
        if path.exists() and any(path.iterdir()):
            raise GraspDataError("already holds files; resume it with --resume or choose another --out", path)
        run = cls(path)
        run.checkpoints.mkdir(parents=True, exist_ok=True)
        record = {"net": net, "origin": origin, "config": config, "data_files": data_files}
        write_text(path / CONFIG, yaml.safe_dump(record, sort_keys=False))
        return run

    @classmethod
    def open(cls, path: Path) -> RunDir:
        run = cls(path)
        if not (run.path / CONFIG).is_file():
            raise GraspDataError(f"not a run directory (no {CONFIG})", path)
        return run

    def record(self) -> dict[str, Any]:
        """{net, origin, config, data_files} as written at creation (runs before data_files: without it)."""
        try:
            data = yaml.safe_load((self.path / CONFIG).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise GraspDataError(f"cannot read the run's config ({exc})", self.path / CONFIG) from None
        if not isinstance(data, dict) or not {"net", "config"} <= set(data):
            raise GraspDataError("not a run config (needs net and config)", self.path / CONFIG)
        return data

    def write_env(self, extra: dict[str, Any]) -> None:
        write_text(self.path / ENV, json.dumps({**environment(), **extra}, indent=2) + "\n")

    def write_summary(self, summary: dict[str, Any]) -> None:
        write_text(self.path / SUMMARY, json.dumps(summary, indent=2) + "\n")

    def summary(self) -> dict[str, Any]:
        path = self.path / SUMMARY
        return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


class CsvLog:
    """An append-only CSV with a fixed header; reopening keeps the rows up to a step (for resume), without those of
    phase `redone` at that step (a validation the resumed run does again)."""

    def __init__(
        self, path: Path, columns: Iterable[str], keep_until: int | None = None, redone: str | None = None
    ):
        self.path = Path(path)
        self.columns = list(columns)
        kept = self._rows_until(keep_until, redone) if keep_until is not None else []
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows(kept)
        write_text(self.path, buffer.getvalue())
        self._file = self.path.open("a", encoding="utf-8", newline="")
        self._writer = csv.writer(self._file, lineterminator="\n")

    def _rows_until(self, step: int, redone: str | None) -> list[list[str]]:
        if not self.path.is_file():
            return []
        with self.path.open(encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
        if not rows or rows[0] != self.columns:
            raise GraspDataError("its columns differ from this run's; cannot resume into it", self.path)
        phase = self.columns.index("phase") if redone is not None else -1
        return [
            r for r in rows[1:] if r and int(r[0]) <= step and not (int(r[0]) == step and r[phase] == redone)
        ]

    def write(self, row: dict[str, Any]) -> None:
        self._writer.writerow([fmt(row.get(c)) for c in self.columns])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _git_commit() -> str:
    root = Path(graspdata.__file__).resolve().parents[1]
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        )  # fmt: skip
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("-dirty" if out.stdout.strip() else "")


def environment() -> dict[str, Any]:
    """Versions, commit, threads (torch's and BLAS's) and devices of this process."""
    import torchvision

    env = {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "argv": sys.argv,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "graspkit": graspdata.__version__,
        "git_commit": _git_commit(),
        "torch": torch.__version__,
        "torchvision": torchvision.__version__,
        "numpy": np.__version__,
        "threads": torch.get_num_threads(),
        "blas_threads": blas_threads(),
        "cuda": torch.cuda.get_device_name() if torch.cuda.is_available() else None,
        **cpu_record(),
    }
    return env


class Board:
    """TensorBoard event files in RUN/tb when the tensorboard package is installed; otherwise nothing."""

    def __init__(self, folder: Path):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            self.writer = None
        else:
            self.writer = SummaryWriter(str(folder))

    def write(self, row: dict[str, Any]) -> None:
        if self.writer is None:
            return
        for key, value in row.items():
            if key not in ("step", "epoch", "phase") and isinstance(value, int | float) and value == value:
                self.writer.add_scalar(f"{row['phase']}/{key}", value, row["step"])

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
