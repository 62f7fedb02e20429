"""Simulated-trial cost: seconds per scene per method, against the scene's own build and render (same run).

One process, one torch thread (as a `grasp-eval sim` worker). For each kind, N scenes run through the same
code as the command (evaluate.sim.trials.run_scene); the baseline is the scene's setup measured in the same
scenes: for single and multiple scenes its build and first render, for occluded and cluttered ones its one build
(each method's round then starts from a reload of it, which its seconds include). Models join with --model /
--peer.
Run: .venv/bin/python bench/sim_eval.py [--scenes N] [--model BUNDLE] [--peer BUNDLE ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import warnings
from pathlib import Path

# bench/train.py would shadow the train package that evaluate imports
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import torch  # noqa: E402

from evaluate.sim.methods import BASELINES, MODEL_METHODS, load_methods  # noqa: E402
from evaluate.sim.scene import SceneConfig, SceneKey  # noqa: E402
from evaluate.sim.trials import Placements, run_scene  # noqa: E402
from graspdata.sim.scenes import KINDS  # noqa: E402
from graspdata.sim.world import World  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=5, help="scenes per kind")
    parser.add_argument("--model", type=Path, help="cascade bundle")
    parser.add_argument("--peer", type=Path, action="append", default=[], help="peer bundle")
    args = parser.parse_args()
    torch.set_num_threads(1)
    names = [*(MODEL_METHODS if args.model else ()), *BASELINES]
    methods = load_methods(names, args.model, args.peer)
    world = World("auto")
    print(f"seconds per scene, {args.scenes} scenes per kind, one process ({world.renderer} renderer)")
    for kind in KINDS:
        rows = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i in range(args.scenes):
                rows.append(run_scene(world, SceneKey(kind, i, 0), SceneConfig(), methods, Placements())[1])
        times = {m.name: statistics.fmean(r["seconds"][m.name] for r in rows) for m in methods}
        base = statistics.fmean(r["seconds"]["setup"] for r in rows)
        cells = "  ".join(f"{name} {s:.2f} s ({s / base:.2f}x)" for name, s in times.items())
        print(f"{kind:<10} setup {base:.2f} s  |  {cells}")


if __name__ == "__main__":
    main()
