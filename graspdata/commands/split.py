"""`graspdata split FILE --kind image|object (--folds K | --fractions F,F[,F]) --seed S [--name NAME]`, or
`graspdata split FILE --reviewed` (/splits/reviewed: train = the samples reviewed in the annotator, test = the rest)."""

from __future__ import annotations

import argparse
from pathlib import Path

from graspdata.errors import GraspDataError
from graspdata.splits import KINDS, SplitSpec, add_reviewed_split, add_splits, parse_fractions


def _fractions(text: str) -> tuple[float, ...]:
    try:
        return parse_fractions(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("split", help="add a seeded image-wise or object-wise split to a file")
    parser.add_argument("file", type=Path, help="unified .h5 file (rewritten atomically)")
    parser.add_argument("--kind", choices=KINDS, help="shuffle samples or whole objects")
    how = parser.add_mutually_exclusive_group(required=True)
    how.add_argument("--folds", type=int, metavar="K", help="K folds fold0..fold{K-1}")
    how.add_argument(
        "--fractions", type=_fractions, metavar="F,F[,F]", help="train,val,test (or train,test) fractions"
    )
    how.add_argument(
        "--reviewed", action="store_true", help="split 'reviewed': train = reviewed samples, test = the rest"
    )
    parser.add_argument("--seed", type=int, help="permutation seed (default 0)")
    parser.add_argument("--name", help="split name (default e.g. image-5fold-seed0)")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.reviewed:
        given = [f"--{k}" for k in ("kind", "seed", "name") if getattr(args, k) is not None]
        if given:
            raise GraspDataError(f"--reviewed takes no {', '.join(given)}: its parts are the review marks")
        parts = add_reviewed_split(args.file)
        print(
            f"{args.file}: wrote /splits/reviewed: train {len(parts['train'])}, test {len(parts['test'])} samples"
        )
        return 0
    if args.kind is None:
        raise GraspDataError("--kind image or --kind object is needed with --folds or --fractions")
    try:
        spec = SplitSpec(args.kind, args.seed or 0, args.folds, args.fractions, args.name)
    except ValueError as exc:
        raise GraspDataError(str(exc)) from None
    parts = add_splits(args.file, [spec])[spec.label]
    sizes = ", ".join(f"{part} {len(index)}" for part, index in parts.items())
    print(f"{args.file}: wrote /splits/{spec.label} ({spec.kind}-wise, seed {spec.seed}): {sizes} samples")
    return 0
