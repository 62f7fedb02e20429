"""Hand-eye calibration accuracy in simulation: each OpenCV solver's error against the truth, over seeds.

For each number of poses and pixel noise, `evaluate.calibration.calibrate` runs with seeds 0..S-1 (the nominal
capture camera, 640x480, the EGL renderer when it loads); the table gives the median translation (mm) and
rotation (degrees) error of every solver, and of the solver `auto` picked (the smallest spread, no truth used)
with how often that was the one with the smallest error.
Run: .venv/bin/python bench/calibration.py [--seeds 5] [--poses 10 20] [--noise 0 0.5 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from evaluate.calibration import SOLVERS, Settings, calibrate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--poses", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    args = parser.parse_args()
    print(f"median over {args.seeds} seeds: translation mm / rotation deg")
    print(
        f"{'N':>3} {'noise':>5}  "
        + "  ".join(f"{name:>12}" for name in SOLVERS)
        + "          auto  best  s/run"
    )
    for poses in args.poses:
        for noise in args.noise:
            start = time.perf_counter()
            runs = [calibrate(Settings(poses=poses, noise=noise, seed=seed)) for seed in range(args.seeds)]
            seconds = (time.perf_counter() - start) / args.seeds
            cells = []
            for name in SOLVERS:
                mm = np.median([r["solvers"][name]["error_mm"] for r in runs])
                deg = np.median([r["solvers"][name]["error_deg"] for r in runs])
                cells.append(f"{mm:6.1f}/{deg:5.2f}")
            auto = [r["solvers"][r["solver"]] for r in runs]
            cells.append(
                f"{np.median([a['error_mm'] for a in auto]):6.1f}/{np.median([a['error_deg'] for a in auto]):5.2f}"
            )
            best = sum(r["solver"] == min(SOLVERS, key=lambda n: r["solvers"][n]["error_mm"]) for r in runs)
            print(f"{poses:>3} {noise:>5}  " + "  ".join(cells) + f"  {best}/{len(runs)}  {seconds:5.1f}")


if __name__ == "__main__":
    main()
