"""`graspdata validate FILE`: exit 0 when the file keeps every invariant of docs/FORMAT.md, else 1."""

from __future__ import annotations

import argparse
import sys

from graspdata.errors import EXIT_INVALID
from graspdata.validate import validate_file


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("validate", help="check a unified file against docs/FORMAT.md")
    parser.add_argument("file", help="unified .h5 file")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    problems = validate_file(args.file, progress=not args.quiet)
    if not problems:
        print(f"{args.file}: valid")
        return 0
    print(f"{args.file}: {len(problems)} violations", file=sys.stderr)
    for problem in problems:
        print(f"  {problem}", file=sys.stderr)
    return EXIT_INVALID
