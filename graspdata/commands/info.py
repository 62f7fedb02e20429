"""`graspdata info FILE [--json]`: what a unified file holds and what it costs per sample."""

from __future__ import annotations

import argparse
import json

from graspdata.info import file_info, format_info


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("info", help="summarise a unified file")
    parser.add_argument("file", help="unified .h5 file")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    info = file_info(args.file)
    print(json.dumps(info, indent=2, default=str) if args.json else format_info(info))
    return 0
