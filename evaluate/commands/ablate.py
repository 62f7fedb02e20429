"""`grasp-eval ablate --model BUNDLE --data FILE ... [--split NAME/PART] [--peer BUNDLE ...] -o RUN_DIR`."""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluate.ablate import VARIANTS, ablate
from graspdata.errors import GraspDataError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("ablate", help="the paper's ablations, the peers and the baselines in one table")
    parser.add_argument("--model", type=Path, required=True, help="cascade bundle directory")
    parser.add_argument("--data", type=Path, nargs="+", required=True, help="unified .h5 files")
    parser.add_argument(
        "--split", default="", metavar="NAME/PART", help="the part to score; every file must have it"
    )
    parser.add_argument(
        "--peer", type=Path, action="append", default=[], help="a peer bundle scored alongside"
    )
    parser.add_argument(
        "--variants", nargs="+", choices=list(VARIANTS), help="a subset of the cascade variants"
    )
    parser.add_argument(
        "--compare", action="append", default=[], metavar="NAME=BUNDLE",
        help="another bundle scored alongside under this row name (e.g. cascade-sim-only=models/sim)",
    )  # fmt: skip
    parser.add_argument(
        "--note", default="", metavar="TEXT",
        help="what the figures are, printed under the table (e.g. development figures: the samples chose rules)",
    )  # fmt: skip
    parser.add_argument("--device", default="cpu")
    parser.add_argument("-o", "--output", type=Path, required=True, help="run directory to create")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(func=run)


def _compare(items: list[str]) -> dict[str, Path]:
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise GraspDataError(f"--compare {item!r}: expected NAME=BUNDLE")
        if name in out:
            raise GraspDataError(f"--compare {name}=... twice; give each bundle its own name")
        out[name] = Path(path)
    return out


def run(args: argparse.Namespace) -> int:
    if args.output.exists() and any(args.output.iterdir()):
        raise GraspDataError("already holds files; choose another -o", args.output)
    ablate(
        args.model, args.data, args.output, split=args.split, peers=args.peer, variants=args.variants,
        device=args.device, progress=not args.quiet, compare=_compare(args.compare), note=args.note,
    )  # fmt: skip
    print((args.output / "ablate.md").read_text(encoding="utf-8"), end="")
    print(f"\nwrote {args.output}/ablate.md, ablate.csv, ablate.json{', note.txt' if args.note else ''}")
    return 0
