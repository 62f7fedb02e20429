"""`graspdata export FILE --to cornell DIR`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from graspdata.export import EXPORTERS


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("export", help="write a unified file out in a dataset's own layout")
    parser.add_argument("file", type=Path, help="unified .h5 file")
    parser.add_argument("--to", choices=sorted(EXPORTERS), required=True, help="layout to write")
    parser.add_argument("dir", type=Path, help="output folder (written in full, then renamed into place)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")
    parser.add_argument(
        "--raw-depth", action="store_true", help="write depth with its NaN holes instead of depth_filled"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    exporter = EXPORTERS[args.to]
    warnings = exporter(
        args.file, args.dir, overwrite=args.overwrite, raw_depth=args.raw_depth, progress=not args.quiet
    )
    for warning in warnings:
        print(f"graspdata: warning: {warning}", file=sys.stderr)
    print(f"wrote {args.dir}")
    return 0
