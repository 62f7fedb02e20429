"""`graspdata merge A.h5 B.h5 [...] -o C.h5`: join files of the same image size, depth kind and quality mode."""

from __future__ import annotations

import argparse

from graspdata.format import COMPRESSIONS
from graspdata.merge import merge


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("merge", help="join unified files (e.g. capture shards) into one")
    parser.add_argument("inputs", nargs="+", help="unified .h5 files, in the order their samples are kept")
    parser.add_argument("-o", "--output", required=True, help="output .h5 file")
    parser.add_argument(
        "--compression", choices=COMPRESSIONS, default="auto", help="HDF5 filters (docs/FORMAT.md)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    n = merge(args.inputs, args.output, compression=args.compression, progress=not args.quiet)
    print(f"wrote {args.output}: {n} samples from {len(args.inputs)} files")
    return 0
