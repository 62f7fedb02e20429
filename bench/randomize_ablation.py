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
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ablate_rows, row_of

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
from evaluate.rectmetric import read_truth
from evaluate.report.picks import outcomes
from evaluate.sim.paired import per_scene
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
        "--seeds", type=int, nargs="+", default=[0],
        help="the demo's --seed k: labelled scenes of capture seed k, mask-only ones of k+1 (so seeds 1 apart "
             "share scenes: take them 2 apart); the training seed stays the preset's",
    )  # fmt: skip
    parser.add_argument(
        "--quick", action="store_true", help="the demo's --quick plan: a smoke run in minutes"
    )
    args = parser.parse_args()
    demo, output = args.demo.resolve(), args.output.resolve()
    missing = [n for n in SHARED if not (demo / "data" / n).is_file()]
    if missing:
        raise SystemExit(f"{demo}: no data/{missing[0]}; give a finished demo with ../shared/realdata")
    for seed in args.seeds:
        plan = replace(QUICK if args.quick else Plan(), seed=seed)
        for name in args.variants:
            recipe = {"randomize": list(VARIANTS[name]), "seed": seed, "plan": "quick" if args.quick else "demo",
                      "demo": str(demo)}  # fmt: skip
            variant(demo, output / folder(name, seed), recipe, plan)
    table = summary(output, check_reproduced(output / "all", demo))
    (output / "ablation.md").write_text(table, encoding="utf-8")
    print("\n" + table, end="")


def folder(name: str, seed: int) -> str:
    return name if seed == 0 else f"{name}-seed{seed}"


def check_reproduced(out: Path, demo: Path) -> str:
    """Whether `all` (seed 0) retrained the demo's own simulation-only cascade byte for byte, as a line."""
    theirs, ours = demo / "bundles" / "cascade-sim", out / "bundles" / "cascade-sim"
    if not theirs.is_dir() or not ours.is_dir():
        return "The demo's cascade-sim was not compared: the demo or `all` (seed 0) has no bundle."
    same = all(filecmp.cmp(ours / w, theirs / w, shallow=False) for w in WEIGHTS)
    why = "" if same else " (expected only for the demo's own seed, plan and CPU code path)"
    return f"`all` (seed 0) retrains the demo's cascade-sim weights byte for byte: {'yes' if same else 'no'}{why}."


def variant(demo: Path, out: Path, recipe: dict, plan: Plan) -> None:
    """Capture, convert, train, bundle and score one variant; one scored before with the same recipe is kept,
    one scored with another is refused."""
    done = out / "result.json"
    if done.is_file():
        before = json.loads(done.read_text(encoding="utf-8"))
        if before.get("recipe") != recipe:
            raise SystemExit(
                f"{out}: scored with another recipe ({before.get('recipe')}); remove it or use another -o"
            )
        return
    shutil.rmtree(out, ignore_errors=True)
    (out / "data").mkdir(parents=True)
    for name in SHARED:
        os.symlink(demo / "data" / name, out / "data" / name)
    d = Demo(out, plan)
    start = time.perf_counter()
    commands = capture_commands(d, tuple(recipe["randomize"]))
    for name in ("train", "masks"):
        d.run("graspdata", *commands[name])
    d.side_by_side([j for j in conversion_jobs(d) if j.name in ("convert-train", "convert-masks")])
    d.side_by_side([j for j in training_jobs(d, []) if j.name in tuple(f"{n}-sim" for n in NETS)])
    bundle = d.path("bundles", "cascade-sim")
    d.run("train", "bundle", *(x for n in NETS for x in (f"--{n}", d.path("runs", f"{n}-sim"))), "-o", bundle)
    built = time.perf_counter() - start
    result = {"recipe": recipe, "build_seconds": round(built), **scores(d, bundle)}
    done.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")


def scores(d: Demo, bundle: str) -> dict:
    """Rectangle-metric hits and detector AP of `bundle` on the real files and the demo's simulated scenes."""
    real = [d.path("data", f) for f in REAL]
    d.run("evaluate", "ablate", "--model", bundle, "--variants", "cascade", "oracle detector", "--data", *real,
          "-o", d.path("eval", "real"), "--quiet")  # fmt: skip
    d.run("evaluate", "ablate", "--model", bundle, "--variants", "cascade", "--data", d.path("data", "held-out.h5"),
          "--split", f"{HELD}/fold1", "-o", d.path("eval", "held-out"), "--quiet")  # fmt: skip
    out = {"rows": [r for run in ("real", "held-out") for r in ablate_rows(d.path("eval", run, "ablate.json"))],
           "box_ap50": {}}  # fmt: skip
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


def per_image(out: Path, result: dict) -> dict[str, bool]:
    """Whether the variant's cascade hits each scored real image (file stem/sample id -> top-1 correct), checked
    against the hits its ablate run counted."""
    hits = {}
    for name in REAL:
        stem = Path(name).stem
        pred = read_predictions(out / "eval" / "real" / stem / "cascade" / "predictions.h5")
        with GraspFile(out / "data" / name) as data:
            scored = np.flatnonzero(read_truth(data).count > 0)  # as the rectangle metric scores them
            found = {f"{stem}/{o.sample_id}": o.correct for o in outcomes(pred, data, scored, "exact")}
        counted = row_of(result["rows"], name, "cascade")["correct"]
        if sum(found.values()) != counted:
            raise SystemExit(
                f"{out}: {sum(found.values())} hits on {name} image by image, {counted} in its table"
            )
        hits.update(found)
    return hits


def paired(a: dict[str, bool], b: dict[str, bool]) -> str:
    """Images only `a` hits / only `b` hits, and the exact McNemar p of that split (evaluate.sim.paired's, as
    the trials pair scenes; conditional on the two trained cascades: it says nothing of how a recipe's cascades
    vary with their scenes)."""
    if a.keys() != b.keys():
        raise SystemExit("two variants scored different real images; rerun both")
    split = per_scene(a, b)
    return f"{split['only_reference']} / {split['only_method']}, p = {split['p']:.2g}"


def collected(output: Path) -> list[tuple[str, Path, dict]]:
    """(row name, folder, result) of every variant scored under `output`, by seed, then in VARIANTS' order."""
    found = []
    for path in output.glob("*/result.json"):
        result = json.loads(path.read_text(encoding="utf-8"))
        name, seed = (
            next(n for n, a in VARIANTS.items() if list(a) == result["recipe"]["randomize"]),
            result["recipe"]["seed"],
        )
        found.append(
            (
                (seed, list(VARIANTS).index(name)),
                name if seed == 0 else f"{name} (seed {seed})",
                path.parent,
                result,
            )
        )
    return [(row, out, result) for _, row, out, result in sorted(found, key=lambda t: t[0])]  # fmt: skip


def base_of(row: str, rows: set[str]) -> str:
    """The row a variant is paired with: `all` of its seed, else (and for `all` of another seed) seed 0's."""
    name, _, seed = row.partition(" (seed ")
    same = f"all (seed {seed}" if seed else "all"
    return same if name != "all" and same in rows else "all"


def summary(output: Path, reproduced: str) -> str:
    """One row per variant and seed scored under `output`, each paired image by image with `all` (base_of); the
    baselines under them (the same in every variant: they train nothing)."""
    found = collected(output)
    images = {row: per_image(out, result) for row, out, result in found}

    def hits(result: dict, data: str, method: str) -> str:
        row = row_of(result["rows"], data, method)
        return "-" if row is None else f"{row['correct']}/{row['scored']}"

    cells = (("real-cornell.h5", "cascade"), ("real-cornell.h5", "oracle detector"),
             ("real-jacquard.h5", "cascade"), ("real-jacquard.h5", "oracle detector"),
             ("held-out.h5", "cascade"))  # fmt: skip
    head = ("| `--randomize` | Cornell (cascade) | Cornell (oracle detector) | Jacquard (cascade) | "
            "Jacquard (oracle detector) | real images only the paired `all` / only this hits (McNemar, given the "
            "two cascades) | box AP@0.5 Cornell / Jacquard | held-out sim fold1 | box AP@0.5 sim test | build "
            "minutes |\n|---|---|---|---|---|---|---|---|---|---|\n")  # fmt: skip
    lines = []
    for row, _, r in found:
        ap, base = r["box_ap50"], base_of(row, set(images))
        pair = (
            f"{paired(images[base], images[row])} (against {base})" if base in images and base != row else "-"
        )
        lines.append(
            f"| {row} | " + " | ".join(hits(r, *c) for c in cells[:4]) + f" | {pair} | {ap['real-cornell']:.3f} / "
            f"{ap['real-jacquard']:.3f} | {hits(r, *cells[4])} | {ap['detector-test']:.3f} | {r['build_seconds'] / 60:.1f} |"
        )  # fmt: skip
    first = found[0][2]
    base = sorted({r["method"] for r in first["rows"]} - {"cascade", "oracle detector"})
    under = "; ".join(
        f"{m}: Cornell {hits(first, 'real-cornell.h5', m)}, Jacquard {hits(first, 'real-jacquard.h5', m)}, "
        f"held-out {hits(first, 'held-out.h5', m)}"
        for m in base
    )
    return head + "\n".join(lines) + f"\n\nBaselines on the same images: {under}.\n\n{reproduced}\n"


if __name__ == "__main__":
    main()
