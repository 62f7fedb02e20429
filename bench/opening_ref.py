"""Q-Net's opening read as a share of its crop (`opening_ref=crop`) or of the object's width (`object`): the
simulation-only cascade of each given draw with its Q-Net retrained under each reference, everything else kept.

A draw is a folder with the demo's layout (a `make demo` output, or a variant of bench/randomize_ablation.py):
data/ with train.h5, held-out.h5 and the real development files, runs/{detector,ynet,qnet}-sim. Q-Net is
retrained from scratch as the demo trains it on simulation (evaluate.demo.training_jobs, the same command) once
per reference, two runs at a time; the reference the draw's own run used is retrained too, so that both rows
come from this code. Each cascade is scored by the same code on:
- ../shared/realdata's 38 development images: the cascade with its own detections and with the true masks
  (oracle detector: what its Y-Net and Q-Net do alone). These images chose parts of the recipe and the opening
  cap was probed on them (docs/crossval.md), so every real figure is a development figure;
- the held-out simulated fold 0, the fold that picks every simulation run's checkpoint: a selection figure;
- Q-Net's own validation on fold 0 at its kept checkpoint (hit rate, median relative opening error, and the
  same error of a constant opening in that reference's units).
The untouched simulated test fold 1 is not scored here.

    python bench/opening_ref.py --draws /tmp/dr/all /tmp/dr/all-seed1 /tmp/dr/all-seed2 -o /tmp/opening-ref
"""

from __future__ import annotations

import argparse
import csv
import filecmp
import json
import os
import shutil
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ablate_rows, row_of

from evaluate.demo import HELD, REAL, Demo, Plan, training_jobs
from evaluate.schedule import Job

REFS = ("crop", "object")
OTHER_NETS = ("detector", "ynet")
SIM_FOLD = f"{HELD}/fold0"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=Path, nargs="+", required=True, help="folders with the demo's layout")
    parser.add_argument("-o", "--output", type=Path, required=True)
    args = parser.parse_args()
    output = args.output.resolve()
    draws = {d.resolve().name: d.resolve() for d in args.draws}
    for draw in draws.values():
        missing = [p for p in ("data/train.h5", "data/held-out.h5", *(f"data/{r}" for r in REAL),
                               *(f"runs/{n}-sim" for n in OTHER_NETS)) if not (draw / p).exists()]  # fmt: skip
        if missing:
            raise SystemExit(f"{draw}: no {missing[0]}; give folders with the demo's layout")
    demos = {name: prepared(draw, output / name) for name, draw in draws.items()}
    jobs = [job for name, d in demos.items() for job in qnet_jobs(name, d)]
    next(iter(demos.values())).side_by_side(jobs)
    results = {name: {ref: scored(d, ref) for ref in REFS} for name, d in demos.items()}
    (output / "results.json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    table = summary(results) + "\n" + reproduced(draws, output)
    (output / "opening_ref.md").write_text(table, encoding="utf-8")
    print("\n" + table, end="")


def prepared(draw: Path, out: Path) -> Demo:
    """A Demo writing under `out` whose data/ links the draw's files and whose runs/ links its other networks."""
    for sub in ("data", "runs"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    links = [("data", f.name) for f in (draw / "data").glob("*.h5")] + [
        ("runs", f"{n}-sim") for n in OTHER_NETS
    ]
    for sub, name in links:
        if not (out / sub / name).exists():
            os.symlink(draw / sub / name, out / sub / name)
    return Demo(out, Plan())


def qnet_jobs(name: str, d: Demo) -> list[Job]:
    """The demo's simulation Q-Net run, once per reference, each into a fresh runs/qnet-<ref>."""
    base = next(j for j in training_jobs(d, []) if j.name == "qnet-sim")
    jobs = []
    for ref in REFS:
        out = d.path("runs", f"qnet-{ref}")
        shutil.rmtree(out, ignore_errors=True)
        args = list(base.args)
        args[args.index("--out") + 1] = out
        jobs.append(replace(base, name=f"{name}-qnet-{ref}", args=(*args, f"opening_ref={ref}")))
    return jobs


def scored(d: Demo, ref: str) -> dict[str, Any]:
    """The cascade with Q-Net `ref`: its rectangle-metric rows on the real files and sim fold 0, and Q-Net's own
    validation at its kept checkpoint."""
    bundle = d.path("bundles", f"cascade-{ref}")
    nets = (("detector", "detector-sim"), ("ynet", "ynet-sim"), ("qnet", f"qnet-{ref}"))
    d.run(
        "train", "bundle", *(x for net, run in nets for x in (f"--{net}", d.path("runs", run))), "-o", bundle
    )
    real = [d.path("data", f) for f in REAL]
    variants = ("--variants", "cascade", "oracle detector")
    d.run("evaluate", "ablate", "--model", bundle, *variants, "--data", *real, "-o", d.path("eval", ref, "real"),
          "--quiet")  # fmt: skip
    d.run("evaluate", "ablate", "--model", bundle, *variants, "--data", d.path("data", "held-out.h5"), "--split",
          SIM_FOLD, "-o", d.path("eval", ref, "sim-fold0"), "--quiet")  # fmt: skip
    rows = [r for run in ("real", "sim-fold0") for r in ablate_rows(d.path("eval", ref, run, "ablate.json"))]
    return {"rows": rows, "qnet_val": kept_validation(Path(d.path("runs", f"qnet-{ref}")))}


def kept_validation(run: Path) -> dict[str, float]:
    """Q-Net's validation metrics at the checkpoint its run kept (its best by hit rate)."""
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    with open(run / "metrics.csv", encoding="utf-8", newline="") as f:
        for row in csv.DictReader(f):
            if row["phase"] == "val" and int(row["step"]) == summary["best_step"]:
                return {k: float(row[k]) for k in ("hit_rate", "opening_error", "constant_error")}
    raise SystemExit(f"{run}: no validation row at its kept step {summary['best_step']}")


def reproduced(draws: dict[str, Path], output: Path) -> str:
    """Per draw, whether its `crop` Q-Net equals the draw's own simulation Q-Net byte for byte, as a line."""
    same = []
    for name, draw in draws.items():
        theirs, ours = (p / "qnet.safetensors" for p in (draw / "bundles" / "cascade-sim", output / name / "bundles"
                                                         / "cascade-crop"))  # fmt: skip
        same.append(
            f"{name}: {'yes' if theirs.is_file() and filecmp.cmp(theirs, ours, shallow=False) else 'no'}"
        )
    return (
        "The `crop` Q-Net retrains the draw's own cascade-sim Q-Net byte for byte: " + "; ".join(same) + ".\n"
    )


def summary(results: dict[str, dict[str, dict[str, Any]]]) -> str:
    """One row per draw and reference: hits of the cascade and of the oracle detector, and Q-Net's validation."""
    cells = [(f, m) for f in (*REAL, "held-out.h5") for m in ("cascade", "oracle detector")]

    def hits(rows: list[dict], data: str, method: str) -> str:
        row = row_of(rows, data, method)
        return "-" if row is None else f"{row['correct']}/{row['scored']}"

    lines = [
        "| draw | opening_ref | Cornell (own / oracle) | Jacquard (own / oracle) | sim fold0, selection (own / "
        "oracle) | Q-Net val hit rate | opening error (constant's) |",
        "|---|---|---|---|---|---|---|",
    ]
    for draw, by_ref in results.items():
        for ref, r in by_ref.items():
            pairs = [" / ".join(hits(r["rows"], *c) for c in cells[k : k + 2]) for k in (0, 2, 4)]
            v = r["qnet_val"]
            lines.append(
                f"| {draw} | {ref} | "
                + " | ".join(pairs)
                + f" | {v['hit_rate']:.3f} | {v['opening_error']:.3f} "
                f"({v['constant_error']:.3f}) |"
            )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
