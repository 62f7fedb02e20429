"""Helpers shared by the benchmark scripts: timing, the real-data location, ratio printing."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"


def best_of(fn: Callable[[], object], repeats: int = 3) -> float:
    """Fastest wall time of `repeats` runs of fn (the least disturbed by a noisy machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def report(
    name: str, rate: float, baseline_name: str, baseline_rate: float, unit: str, target: float
) -> bool:
    """Print a rate next to its same-run baseline and whether the ratio meets the target."""
    ratio = rate / baseline_rate
    verdict = "ok" if ratio >= target else "BELOW TARGET"
    print(
        f"{name}: {rate:.1f} {unit}  |  {baseline_name}: {baseline_rate:.1f} {unit}  |  "
        f"ratio {ratio:.2f}x (target >= {target}x) {verdict}"
    )
    return ratio >= target
