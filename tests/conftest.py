"""Shared fixtures. Under CI=true the real-data and browser tiers must run: a missing prerequisite fails."""

from __future__ import annotations

import os
import shutil
import signal
from pathlib import Path

import pytest
import torch

from graspdata import interrupts
from graspdata.threads import one_blas_thread

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))  # pytest-xdist's processes (make test: 2)
if WORKERS > 1:  # they share the cores: torch and OpenMP in each worker, and in what it starts, take a share
    THREADS = max(1, len(os.sched_getaffinity(0)) // WORKERS)
    os.environ["OMP_NUM_THREADS"] = str(THREADS)
    torch.set_num_threads(THREADS)
one_blas_thread()  # as every command line runs
LONGEST = "test_demo_end_to_end.py"  # minutes; every other slow test takes seconds


def _order(item: pytest.Item) -> int:
    if item.path.name == LONGEST:
        return 0
    return 2 if item.get_closest_marker("slow") else 1


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The shrunken demo first and the other slow tests last (stable otherwise): xdist's work stealing gives each
    worker one end of the list, so one starts on the demo while the other takes the slow tests after its fast
    ones, and they finish together."""
    items.sort(key=_order)


def _require(ok: bool, what: str) -> None:
    if ok:
        return
    if IN_CI:
        pytest.fail(f"{what} is required under CI")
    pytest.skip(f"{what} not available")


@pytest.fixture(scope="session")
def realdata() -> Path:
    """../shared/realdata (skips outside CI when it is missing)."""
    _require(REALDATA.is_dir(), f"real sample data at {REALDATA}")
    return REALDATA


@pytest.fixture(scope="session")
def chromium() -> str:
    """Path of Debian's Chromium for Playwright (skips outside CI when it is missing)."""
    path = shutil.which("chromium")
    _require(path is not None, "chromium")
    return path


@pytest.fixture
def one_thread():
    """One intra-op torch thread while a test runs (the same arithmetic on every machine), restored after."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def egl() -> None:
    """PyBullet's EGL renderer plugin loads here (skips outside CI when it does not)."""
    from graspdata.errors import GraspDataError
    from graspdata.sim.world import resolve_renderer

    try:
        ok = resolve_renderer("egl") == "egl"
    except GraspDataError:
        ok = False
    _require(ok, "the EGL renderer plugin")


@pytest.fixture(autouse=True)
def _signal_handlers(monkeypatch):
    """Each test starts with no Ctrl-C taken and leaves SIGINT, SIGTERM and SIGUSR1 as it found them: a command
    line run in-process installs its own (graspdata.commandline, graspdata.interrupts)."""
    monkeypatch.setattr(interrupts, "TAKEN", interrupts.Interruption())
    monkeypatch.setattr(interrupts, "EARLY", [])
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)}
    yield
    for sig, handler in saved.items():
        if handler is not None:
            signal.signal(sig, handler)
