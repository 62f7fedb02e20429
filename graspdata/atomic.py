"""Temporary output names, renamed into place when complete, and their removal when a run is killed."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from graspdata.errors import GraspDataError

_ISSUED: set[Path] = set()


def temporary_path(path: str | Path) -> Path:
    """Where an output is written until it is complete (a hidden name that never looks finished)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    _ISSUED.add(tmp)
    return tmp


def remove_temporaries() -> None:
    """Delete every temporary output this process started and did not rename into place."""
    for tmp in list(_ISSUED):
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)


def fsync(path: str | Path) -> None:
    """Flush a file (or a folder's entries) to disk, so a rename after it survives a power cut."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_text(path: str | Path, text: str) -> None:
    """Replace a small text file atomically (a temporary name, then a rename)."""
    path = Path(path)
    tmp = temporary_path(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def claim_record(path: Path, record: dict, check: Callable[[dict], None], what: str) -> None:
    """Write a run's JSON record (its folder made), or pass the one already there to `check`, which raises
    when it describes another run; a folder that cannot be written or broken JSON is one line."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists():
            check(json.loads(path.read_text(encoding="utf-8")))
            return
        write_text(path, json.dumps(record, indent=2) + "\n")
    except OSError as exc:
        raise GraspDataError(f"cannot write the {what} ({exc.strerror or exc})", path.parent) from None
    except ValueError:
        raise GraspDataError("is not valid JSON", path) from None
