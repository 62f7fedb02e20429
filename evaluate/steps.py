"""graspkit commands run one after another, each in a fresh process forked from a server that has imported the
command lines once (torch, torchvision and the rest cost seconds per process; the demo runs about 40 steps).

A forked step starts from the server's state, not from the previous step's, so nothing one step sets (torch's
threads, its deterministic mode, an RNG) reaches the next: the same isolation as a new interpreter. Where the
platform has no forkserver, each step is a new interpreter.
"""

from __future__ import annotations

import importlib
import multiprocessing
import subprocess
import sys

CLIS = {"graspdata": "graspdata.cli", "train": "train.cli", "evaluate": "evaluate.cli"}
# imported late by the commands (train.tasks.task_class), so preloaded as well
TASKS = ("train.tasks.detector", "train.tasks.ynet", "train.tasks.qnet", "train.tasks.generative")


def _step(cli: str, args: list[str]) -> None:
    """In the forked process: one command line's main, its return value the exit code. The start method goes back
    to the platform's default, as in a new interpreter (a forked child inherits "forkserver", and DataLoader
    workers started that way would import torch again)."""
    multiprocessing.set_start_method(None, force=True)
    sys.argv = [cli, *args]
    raise SystemExit(importlib.import_module(cli).main(args))


class Steps:
    """Runs `python -m <module> <args>` for the modules named in `clis` and returns the exit code."""

    def __init__(self, clis: dict[str, str] = CLIS, preload: tuple[str, ...] = TASKS) -> None:
        self.clis = clis
        self.context = None
        if "forkserver" in multiprocessing.get_all_start_methods():
            self.context = multiprocessing.get_context("forkserver")
            self.context.set_forkserver_preload([*clis.values(), *preload])

    def run(self, module: str, args: list[str]) -> int:
        sys.stdout.flush()
        sys.stderr.flush()
        cli = self.clis[module]
        if self.context is None:
            code = f"import sys; from {cli} import main; raise SystemExit(main(sys.argv[1:]))"
            return subprocess.run([sys.executable, "-c", code, *args]).returncode
        process = self.context.Process(target=_step, args=(cli, args), name=f"{module} step")
        process.start()
        process.join()
        return process.exitcode if process.exitcode >= 0 else 128 - process.exitcode
