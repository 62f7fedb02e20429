"""The `graspdata` command line: one sub-command per module of `graspdata.commands`."""

from __future__ import annotations

import argparse

from graspdata import __version__, commands
from graspdata.commandline import add_commands, run


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspdata", description="Grasp datasets in the unified HDF5 format."
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    add_commands(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"), commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; user errors print one line and return a non-zero exit code."""
    return run("graspdata", build_parser, argv)
