"""The `graspdata` command line: one sub-command per module of `graspdata.commands`."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys

from graspdata import __version__, commands
from graspdata.atomic import remove_temporaries
from graspdata.errors import GraspDataError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspdata", description="Grasp datasets in the unified HDF5 format."
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"graspdata.commands.{info.name}").register(sub)
    return parser


def _terminate(signum, frame) -> None:
    """SIGTERM: remove the unfinished outputs and exit at once (an exception raised here could be swallowed
    by a callback running inside h5py, and the run would go on)."""
    remove_temporaries()
    print("graspdata: terminated; unfinished outputs were removed", file=sys.stderr)
    os._exit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Run one command; user errors print one line and return a non-zero exit code."""
    signal.signal(signal.SIGTERM, _terminate)
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GraspDataError as exc:
        print(f"graspdata: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("graspdata: interrupted; unfinished outputs were removed", file=sys.stderr)
        return 130
