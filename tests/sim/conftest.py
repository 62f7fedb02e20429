"""A PyBullet world per test module (connecting is the slow part; every test resets what it uses)."""

from __future__ import annotations

import pytest

from graspdata.sim.world import World


@pytest.fixture(scope="module")
def world():
    w = World("auto")
    yield w
    w.close()
