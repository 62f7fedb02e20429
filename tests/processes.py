"""Process helpers shared by the tests of stopping (Ctrl-C, SIGTERM): waiting for a pid file, and for an end."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

POLL_S = 0.05


def alive(pid: int) -> bool:
    """Whether the process runs (a zombie, ended but not yet reaped, counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.is_file() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z")


def wait_for_pids(*paths: Path, proc: subprocess.Popen | None = None, timeout_s: float = 30.0) -> list[int]:
    """The pids that a test's processes write into `paths`, once every file holds one (or `proc` has ended, or
    `timeout_s` passed: then reading a missing pid fails the test)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not (proc is not None and proc.poll() is not None):
        if all(p.is_file() and p.read_text() for p in paths):
            break
        time.sleep(POLL_S)
    return [int(p.read_text()) for p in paths]


def ends(pid: int, timeout_s: float = 10.0) -> bool:
    """Whether the process is gone within `timeout_s` (ending takes a moment after SIGTERM)."""
    deadline = time.monotonic() + timeout_s
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(POLL_S)
    return not alive(pid)
