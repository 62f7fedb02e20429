"""The `grasp-eval` command line: one sub-command per module of `evaluate.commands`."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys

from evaluate import commands
from graspdata import __version__
from graspdata.atomic import remove_temporaries
from graspdata.errors import GraspDataError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="grasp-eval", description="Evaluate grasp detectors: predictions, metrics, speed, simulation."
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"evaluate.commands.{info.name}").register(sub)
    return parser


def _terminate(signum, frame) -> None:
    """SIGTERM: remove the unfinished outputs and exit at once."""
    remove_temporaries()
    print("grasp-eval: terminated; unfinished outputs were removed", file=sys.stderr)
    os._exit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Run one command; user errors print one line and return a non-zero exit code."""
    signal.signal(signal.SIGTERM, _terminate)
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GraspDataError as exc:
        print(f"grasp-eval: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        remove_temporaries()
        print("grasp-eval: interrupted; unfinished outputs were removed", file=sys.stderr)
        return 130
