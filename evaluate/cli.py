"""The `grasp-eval` command line: one sub-command per module of `evaluate.commands`."""

from __future__ import annotations

import argparse

from evaluate import commands
from graspdata import __version__
from graspdata.commandline import add_commands, run


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="grasp-eval", description="Evaluate grasp detectors: predictions, metrics, speed, simulation."
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    add_commands(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"), commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; user errors print one line and return a non-zero exit code."""
    return run("grasp-eval", build_parser, argv)
