"""What every graspkit command line shares: sub-commands from a package, one-line errors, SIGTERM cleanup, one
BLAS thread."""

from __future__ import annotations

import argparse
import importlib
import multiprocessing
import os
import pkgutil
import signal
import sys
from collections.abc import Callable
from types import ModuleType

from graspdata import interrupts
from graspdata.atomic import remove_temporaries
from graspdata.errors import GraspDataError
from graspdata.imagecache import cache_budget
from graspdata.interrupts import interrupted_once, raise_if_relayed
from graspdata.threads import one_blas_thread


def add_commands(sub: argparse._SubParsersAction, package: ModuleType) -> None:
    """Register every module of `package`: each defines `register(subparsers)` and sets `func`."""
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        importlib.import_module(f"{package.__name__}.{info.name}").register(sub)


def run(prog: str, build_parser: Callable[[], argparse.ArgumentParser], argv: list[str] | None) -> int:
    """Parse and run one command: user errors print one line and give their exit code, Ctrl-C exits 130 (also
    a parent's Ctrl-C passed on, unless the terminal's came first: graspdata.interrupts), and
    SIGTERM removes the unfinished outputs, ends the worker processes and exits at once (an exception raised from
    the handler could be swallowed by a callback running inside h5py, and the run would go on)."""

    def terminate(signum: int, frame: object) -> None:
        for sig in (signal.SIGINT, interrupts.RELAY):  # nothing cuts the cleanup short
            if sig is not None:
                signal.signal(sig, signal.SIG_IGN)
        remove_temporaries()
        for child in multiprocessing.active_children():  # worker pools: os._exit skips their shutdown
            child.terminate()
        print(f"{prog}: terminated; unfinished outputs were removed", file=sys.stderr)
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, terminate)
    one_blas_thread()
    args = build_parser().parse_args(argv)
    with interrupted_once():  # the cleanup below too: a late relay must not cut it short
        try:
            raise_if_relayed()  # a parent's Ctrl-C in the step's first milliseconds
            cache_budget()  # a bad GRASPKIT_IMAGE_CACHE_MB stops here, before any worker reads an image
            return int(args.func(args) or 0)
        except GraspDataError as exc:
            interrupts.TAKEN.take()  # the command is ending: a parent's Ctrl-C must not cut its cleanup short
            remove_temporaries()
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:
            remove_temporaries()
            print(f"{prog}: interrupted; unfinished outputs were removed", file=sys.stderr)
            return 130
