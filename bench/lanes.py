"""The demo's training stage two runs at a time (one thread each) against one at a time (every core), on a
previous demo's data, each network's steps scaled down by the same factor so the mix of work stays the demo's.

Both arms run the demo's own job list (`evaluate.demo.training_jobs`); they alternate, and each side's time is
its best over the rounds (the machine's speed drifts by up to 1.5x over hours).

    python bench/lanes.py --demo demo --scale 6 --rounds 2
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from common import report

from evaluate import demo


def scaled(steps: dict[str, int], scale: float) -> tuple[tuple[str, str], ...]:
    """--set keys of `steps` / scale, validated and checkpointed once, at the end (the detector on as many of
    its validation images as its two validations of 80 would give in the scaled steps)."""
    keys = []
    for net, n in steps.items():
        k = max(2, round(n / scale))
        extra = (
            f" warmup_steps={max(1, k // 15)} val_limit={max(2, round(160 / scale))}"
            if net == "detector"
            else ""
        )
        keys.append((net, f"steps={k} val_every={k} checkpoint_every={k}{extra}"))
    return tuple(keys)


def arm(source: Path, lanes: int, scale: float) -> float:
    """Seconds for the training stage of `lanes` lanes in a fresh folder reading `source`'s data."""
    with tempfile.TemporaryDirectory(prefix="bench-lanes-") as tmp:
        out = Path(tmp)
        (out / "data").symlink_to((source / "data").resolve())
        base = demo.Plan()
        steps = demo.planned_steps(base)
        simulation, tuning = ({n: s[k] for n, s in steps.items()} for k in (0, 1))
        plan = replace(base, lanes=lanes, overrides=scaled(simulation, scale), tunes=scaled(tuning, scale))
        d = demo.Demo(out, plan)
        d.lanes.echo = lambda line: None
        jobs = demo.training_jobs(d, demo.real_files(d))
        start = time.perf_counter()
        with demo.sigterm_stops():  # `kill` ends the running runs too
            d.side_by_side(jobs)
        seconds = time.perf_counter() - start
        shutil.rmtree(out / "runs", ignore_errors=True)
    return seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--demo", type=Path, default=Path("demo"), help="a finished demo's folder (its data/)"
    )
    parser.add_argument("--scale", type=float, default=6.0, help="divide every network's steps by this")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    if not (args.demo / "data" / "train.h5").is_file():
        raise SystemExit(
            f"bench/lanes.py: {args.demo}/data/train.h5 not found; run `make demo` first or pass --demo"
        )
    times: dict[int, list[float]] = {1: [], 2: []}
    try:
        for r in range(args.rounds):
            for lanes in (2, 1) if r % 2 else (1, 2):
                times[lanes].append(arm(args.demo, lanes, args.scale))
                print(f"round {r + 1}: {lanes} lane(s) {times[lanes][-1]:.0f} s", flush=True)
    except demo.Terminated:
        print("bench/lanes.py: terminated; the running runs were ended", file=sys.stderr)
        return 143
    serial, side = min(times[1]), min(times[2])
    ok = report(
        "two lanes, one thread each", 3600 / side, "one lane, every core", 3600 / serial, "stages/h", 1.0
    )
    print(f"best: one lane {serial:.0f} s, two lanes {side:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
