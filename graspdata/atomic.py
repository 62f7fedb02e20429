"""Temporary output names, renamed into place when complete, and their removal when a run is killed."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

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
