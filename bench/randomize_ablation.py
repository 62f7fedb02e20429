"""What each domain-randomisation component adds on real images: the demo's simulation-only cascade retrained
with its training scenes' `--randomize` set to `all` (the demo's), `all` less one component, and `none`.

Each variant captures its own training scenes (the demo's seeds, counts and height range: evaluate.demo's
capture_commands) and trains the detector, Y-Net and Q-Net as `make demo` trains them on simulation
(evaluate.demo.training_jobs, two at a time, each validated on the given demo's simulated scenes, which stay
unrandomised and shared). Every variant is then scored by the same code on the same data:
- ../shared/realdata's 38 development images, as the demo converted them: the rectangle metric of the cascade
  and of the cascade given the true masks (oracle detector: what its Y-Net and Q-Net do alone), and the
  detector's box AP@0.5 with torchvision's 1000 proposals (the second look's count);
- the demo's held-out simulated scenes of test objects (fold1) and its detector test scenes.
The baselines (depth heuristic, mask heuristic and random grasp on the true masks) are scored beside them.
Those real images chose parts of the recipe (docs/crossval.md), so every real figure is a development figure.
On the demo's code path, `all` retrains the demo's cascade-sim byte for byte (printed as a check). Each further
`--seeds` value repeats the variants on other training scenes (the demo's `--seed`): how far `all` moves with its
scenes alone is the yardstick for what any one component changes.

    python bench/randomize_ablation.py --demo demo -o /tmp/dr [--variants all none no-depth ...] [--seeds 0 1]
        [--quick]
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from evaluate.demo import (
    HELD,
    QUICK,
    REAL,
    Demo,
    Plan,
    capture_commands,
    conversion_jobs,
    training_jobs,
)
from evaluate.predictions import read_predictions
from evaluate.report.picks import outcomes
from evaluate.sim.paired import mcnemar_p
from graspdata.format import GraspFile
from graspdata.sim.randomize import COMPONENTS

HEIGHTS = ("--height-range", "0.3", "1.2")  # the demo's, read by the camera component only
VARIANTS = {
    "all": ("--randomize", "all", *HEIGHTS),
    "none": ("--randomize", "none"),
    **{f"no-{c}": ("--randomize", ",".join(o for o in COMPONENTS if o != c), *HEIGHTS) for c in COMPONENTS},
}
NETS = ("detector", "ynet", "qnet")
SHARED = ("held-out.h5", "detector-val.h5", "detector-test.h5", *REAL)  # the demo's files every variant reads
WEIGHTS = tuple(f"{net}.safetensors" for net in NETS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demo", type=Path, required=True, help="a finished `make demo` output directory")
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=[0], help="the demo's --seed: each moves every training scene"
    )
    parser.add_argument(
        "--quick", action="store_true", help="the demo's --quick plan: a smoke run in minutes"
    )
    args = parser.parse_args()
    missing = [n for n in SHARED if not (args.demo / "data" / n).is_file()]
    if missing:
        raise SystemExit(f"{args.demo}: no data/{missing[0]}; give a finished demo with ../shared/realdata")
    results, images, bases = {}, {}, {}
    for seed in args.seeds:
        plan = replace(QUICK if args.quick else Plan(), seed=seed)
        for name in args.variants:
            row, folder = (name, name) if seed == 0 else (f"{name} (seed {seed})", f"{name}-seed{seed}")
            out = args.output.resolve() / folder
            results[row] = variant(args.demo.resolve(), out, VARIANTS[name], plan)
            images[row], bases[row] = per_image(out), "all" if seed == 0 else f"all (seed {seed})"
        if seed == 0 and "all" in args.variants and not args.quick:
            check_reproduced(args.output / "all", args.demo)
    table = summary(results, images, bases)
    (args.output / "ablation.md").write_text(table, encoding="utf-8")
    (args.output / "ablation.json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    print("\n" + table, end="")


def check_reproduced(out: Path, demo: Path) -> None:
    """Print whether `all` retrained the demo's own simulation-only cascade byte for byte."""
    theirs = demo / "bundles" / "cascade-sim"
    if theirs.is_dir():
        ours = out / "bundles" / "cascade-sim"
        same = all(filecmp.cmp(ours / w, theirs / w, shallow=False) for w in WEIGHTS)
        print(f"all: the demo's cascade-sim weights byte for byte: {'yes' if same else 'no'}", flush=True)


def variant(demo: Path, out: Path, randomize: tuple[str, ...], plan: Plan) -> dict:
    """Capture, convert, train, bundle and score one variant (a variant scored before is read back)."""
    done = out / "result.json"
    if done.is_file():
        return json.loads(done.read_text(encoding="utf-8"))
    shutil.rmtree(out, ignore_errors=True)
    (out / "data").mkdir(parents=True)
    for name in SHARED:
        os.symlink(demo / "data" / name, out / "data" / name)
    d = Demo(out, plan)
    start = time.perf_counter()
    commands = capture_commands(d, randomize)
    for name in ("train", "masks"):
        d.run("graspdata", *commands[name])
    d.side_by_side([j for j in conversion_jobs(d) if j.name in ("convert-train", "convert-masks")])
    d.side_by_side([j for j in training_jobs(d, []) if j.name in tuple(f"{n}-sim" for n in NETS)])
    bundle = d.path("bundles", "cascade-sim")
    d.run("train", "bundle", *(x for n in NETS for x in (f"--{n}", d.path("runs", f"{n}-sim"))), "-o", bundle)
    built = time.perf_counter() - start
    result = {"randomize": list(randomize), "seconds": round(built), **scores(d, bundle)}
    done.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result


def scores(d: Demo, bundle: str) -> dict:
    """Rectangle-metric hits and detector AP of `bundle` on the real files and the demo's simulated scenes."""
    real = [d.path("data", f) for f in REAL]
    d.run("evaluate", "ablate", "--model", bundle, "--variants", "cascade", "oracle detector", "--data", *real,
          "-o", d.path("eval", "real"), "--quiet")  # fmt: skip
    d.run("evaluate", "ablate", "--model", bundle, "--variants", "cascade", "--data", d.path("data", "held-out.h5"),
          "--split", f"{HELD}/fold1", "-o", d.path("eval", "held-out"), "--quiet")  # fmt: skip
    out = {"rows": rows(d, "real") + rows(d, "held-out"), "box_ap50": {}}
    for name, files, proposals in [(Path(f).stem, [f], "1000") for f in real] + [
        ("detector-test", [d.path("data", "detector-test.h5")], "0")
    ]:
        path = d.path("eval", f"ap-{name}.json")
        d.run(
            "evaluate",
            "detector-ap",
            "--model",
            bundle,
            "--data",
            *files,
            "--proposals",
            proposals,
            "-o",
            path,
        )
        out["box_ap50"][name] = json.loads(Path(path).read_text(encoding="utf-8"))["kinds"]["all"]["box_ap50"]
    return out


def rows(d: Demo, run: str) -> list[dict]:
    with open(d.path("eval", run, "ablate.json"), encoding="utf-8") as f:
        return [{k: r[k] for k in ("data", "method", "correct", "scored")} for r in json.load(f)]


def per_image(out: Path) -> dict[str, bool]:
    """Whether the variant's cascade hits each real image (file stem/sample id -> top-1 correct)."""
    hits = {}
    for name in REAL:
        stem = Path(name).stem
        pred = read_predictions(out / "eval" / "real" / stem / "cascade" / "predictions.h5")
        with GraspFile(out / "data" / name) as data:
            for o in outcomes(pred, data, np.arange(len(data)), "exact"):
                hits[f"{stem}/{o.sample_id}"] = o.correct
    return hits


def paired(a: dict[str, bool], b: dict[str, bool]) -> str:
    """Images only `a` hits / only `b` hits, and the exact McNemar p of that split."""
    only_a = sum(a[k] and not b[k] for k in a)
    only_b = sum(b[k] and not a[k] for k in a)
    return f"{only_a} / {only_b}, p = {mcnemar_p(only_a, only_b):.2g}"


def summary(results: dict[str, dict], images: dict[str, dict[str, bool]], bases: dict[str, str]) -> str:
    """One row per variant and seed, paired image by image with `all` of its seed where that ran; the baselines
    under it (the same in every variant: they train nothing)."""

    def hits(result: dict, data: str, method: str) -> str:
        row = next((r for r in result["rows"] if r["data"] == data and r["method"] == method), None)
        return "-" if row is None else f"{row['correct']}/{row['scored']}"

    cells = (("real-cornell.h5", "cascade"), ("real-cornell.h5", "oracle detector"),
             ("real-jacquard.h5", "cascade"), ("real-jacquard.h5", "oracle detector"),
             ("held-out.h5", "cascade"))  # fmt: skip
    head = ("| `--randomize` | Cornell (cascade) | Cornell (oracle detector) | Jacquard (cascade) | "
            "Jacquard (oracle detector) | real images only `all` / only this variant hits | box AP@0.5 Cornell / "
            "Jacquard | held-out sim fold1 | box AP@0.5 sim test | minutes |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n")  # fmt: skip
    lines = []
    for name, r in results.items():
        ap = r["box_ap50"]
        base = bases[name]
        pair = paired(images[base], images[name]) if base in images and name != base else "-"
        lines.append(
            f"| {name} | " + " | ".join(hits(r, *c) for c in cells[:4]) + f" | {pair} | {ap['real-cornell']:.3f} / "
            f"{ap['real-jacquard']:.3f} | {hits(r, *cells[4])} | {ap['detector-test']:.3f} | {r['seconds'] / 60:.1f} |"
        )  # fmt: skip
    first = next(iter(results.values()))
    base = sorted({r["method"] for r in first["rows"]} - {"cascade", "oracle detector"})
    under = "; ".join(
        f"{m}: Cornell {hits(first, 'real-cornell.h5', m)}, Jacquard {hits(first, 'real-jacquard.h5', m)}, "
        f"held-out {hits(first, 'held-out.h5', m)}"
        for m in base
    )
    return head + "\n".join(lines) + f"\n\nBaselines on the same images: {under}.\n"


if __name__ == "__main__":
    main()
