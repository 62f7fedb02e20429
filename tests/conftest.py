"""Shared fixtures. Under CI=true the real-data and browser tiers must run: a missing prerequisite fails."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import torch

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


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
