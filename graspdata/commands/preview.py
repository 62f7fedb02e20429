"""`graspdata preview FILE (--index I | --id ID) -o OUT.png`."""

from __future__ import annotations

import argparse

from graspdata.preview import preview


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("preview", help="draw one sample (rectangles, depth, quality) to a PNG")
    parser.add_argument("file", help="unified .h5 file")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--index", type=int, help="sample index")
    which.add_argument("--id", dest="sample_id", help="sample id, e.g. cornell/pcd0100")
    parser.add_argument("-o", "--output", required=True, help="output PNG")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(preview(args.file, args.output, index=args.index, sample_id=args.sample_id))
    return 0
