"""`grasp-eval crossval --data FILE ... --kind image|object --folds K --nets cascade,grconvnet --preset P -o DIR`.

k-fold cross-validation of every method on the same folds, with the baselines beside them (evaluate.crossval,
docs/crossval.md). Data may be files or datasets.yaml names; DIR may hold an interrupted run of the same plan,
which goes on where it stopped.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from evaluate.crossval import NETS, Plan, crossval
from graspdata.errors import GraspDataError
from train.data.sources import resolve_paths


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("crossval", help="k-fold cross-validation: train every fold, score every method")
    p.add_argument(
        "--data", nargs="+", required=True, metavar="FILE_OR_NAME", help="unified files or dataset names"
    )
    p.add_argument(
        "--kind", choices=("image", "object"), required=True, help="image-wise or object-wise folds"
    )
    p.add_argument("--folds", type=int, required=True, help="K of the split {kind}-{K}fold-seed{S}")
    p.add_argument("--seed", type=int, default=0, help="the split's seed (default 0)")
    p.add_argument("--nets", default="cascade,grconvnet", help=f"comma list of {', '.join(NETS)}")
    p.add_argument(
        "--preset", required=True, help="the training preset of every network (grasp-train presets)"
    )
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="[NET.]KEY=VALUE",
                   help="a training key for one network (qnet.steps=500) or all (steps=500)")  # fmt: skip
    p.add_argument("--init", action="append", default=[], metavar="NET=SOURCE",
                   help="start NET (or cascade: its three networks) from a bundle, run or weights file")  # fmt: skip
    p.add_argument("--extra-data", nargs="+", default=[], metavar="FILE_OR_NAME",
                   help="files of which every sample trains in every fold (e.g. simulated scenes)")  # fmt: skip
    p.add_argument("--compare", action="append", default=[], metavar="NAME=BUNDLE",
                   help="a bundle scored on every test fold without training (e.g. the simulation-only cascade)")  # fmt: skip
    p.add_argument("--selection-folds", default="", metavar="I,J",
                   help="folds that chose settings (tuning): trained and scored, shown apart, out of the mean")  # fmt: skip
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    p.add_argument("--lanes", type=int, default=1,
                   help="training runs at once, sharing the cores (default 1; 2 on a 2-core CPU: docs/crossval.md)")  # fmt: skip
    p.add_argument(
        "-o", "--output", type=Path, required=True, help="output directory (resumed if it holds one)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no commands echoed, no progress bars")
    p.set_defaults(func=run)


def _pairs(items: list[str], flag: str) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            raise GraspDataError(f"{flag} {item!r}: expected NAME=VALUE")
        out[key] = value
    return out


def _sets(items: list[str]) -> dict[str, list[str]]:
    """[NET.]KEY=VALUE -> {NET or "": [KEY=VALUE, ...]}."""
    out: dict[str, list[str]] = {}
    for item in items:
        key, sep, _ = item.partition("=")
        if not sep:
            raise GraspDataError(f"--set {item!r}: expected [NET.]KEY=VALUE")
        net, dot, _ = key.partition(".")
        out.setdefault(net if dot else "", []).append(item.partition(".")[2] if dot else item)
    return out


def plan_from(args: argparse.Namespace) -> Plan:
    nets = tuple(n.strip() for n in args.nets.split(",") if n.strip())
    unknown = [n for n in nets if n not in NETS]
    if unknown or not nets:
        raise GraspDataError(f"--nets: {', '.join(unknown) or 'none'} not among {', '.join(NETS)}")
    if args.lanes < 1:
        raise GraspDataError(f"--lanes must be >= 1, not {args.lanes}")
    if args.folds < 2:
        raise GraspDataError(f"--folds must be >= 2, not {args.folds}")
    compare = {name: Path(path) for name, path in _pairs(args.compare, "--compare").items()}
    try:
        selection = tuple(int(k) for k in args.selection_folds.split(",") if k.strip())
    except ValueError:
        raise GraspDataError(
            f"--selection-folds {args.selection_folds!r}: expected fold numbers, e.g. 0,2"
        ) from None
    if any(not 0 <= k < args.folds for k in selection) or len(selection) >= args.folds:
        raise GraspDataError(
            f"--selection-folds {args.selection_folds!r}: folds of 0..{args.folds - 1}, not all"
        )
    for path in compare.values():
        if not (path / "bundle.json").is_file():
            raise GraspDataError("--compare: not a model bundle (no bundle.json)", path)
    return Plan(
        data=resolve_paths(args.data), kind=args.kind, folds=args.folds, seed=args.seed, nets=nets,
        preset=args.preset, sets=_sets(args.set), init=_pairs(args.init, "--init"),
        extra=resolve_paths(args.extra_data) if args.extra_data else [], compare=compare, selection=selection,
        device=args.device, quiet=args.quiet, lanes=args.lanes,
    )  # fmt: skip


def warn_unequal_init(plan: Plan) -> None:
    """A warning when --init starts some trained methods from pretrained weights and others from scratch."""
    started = [n for n in plan.nets if n in plan.init]
    scratch = [n for n in plan.nets if n not in plan.init]
    if started and scratch:
        print(
            f"grasp-eval: warning: --init starts {', '.join(started)} from pretrained weights but "
            f"{', '.join(scratch)} from scratch: their gap mixes in the pretraining",
            file=sys.stderr,
        )


def run(args: argparse.Namespace) -> int:
    plan = plan_from(args)
    warn_unequal_init(plan)
    summary = crossval(plan, args.output)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print((args.output / "crossval.md").read_text(encoding="utf-8"), end="")
        print(f"\nwrote {args.output}/crossval.md, crossval.csv, crossval.json")
    return 0
