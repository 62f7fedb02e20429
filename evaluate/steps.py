"""graspkit commands, each in a fresh process forked from a server that has imported the command lines once
(torch, torchvision and the rest cost seconds per process; the demo runs about 40 steps): `run` waits for one,
`start` returns it running, its output into a log if given (evaluate.schedule runs several side by side).

A forked step starts from the server's state, not from the previous step's, so nothing one step sets (torch's
threads, its deterministic mode, an RNG) reaches the next: the same isolation as a new interpreter, with these
differences: the environment is the one the server started with (at the first step), stdin is /dev/null, and
the step ends without running atexit handlers (every graspkit writer closes its files itself). Only on Linux:
elsewhere (macOS's system libraries are not fork-safe, Windows has no forkserver) each step is a new
interpreter.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

from graspdata.interrupts import RELAY, defer_relay

CLIS = {"graspdata": "graspdata.cli", "train": "train.cli", "evaluate": "evaluate.cli"}
SHOWN = {"graspdata": "graspdata", "train": "grasp-train", "evaluate": "grasp-eval"}  # the installed commands
# imported late by the commands (train.tasks.task_class), so preloaded as well
TASKS = ("train.tasks.detector", "train.tasks.ynet", "train.tasks.qnet", "train.tasks.generative")
GRACE_S = 30  # after Ctrl-C, how long a step may take to stop by itself (training finishes its step)
KILL_AFTER_S = 10  # after SIGTERM, how long a step may take to clean up before SIGKILL


def _program(cli: str) -> str:
    """What sys.argv[0] is under `python -m <package>`: the package's __main__.py (runs record it)."""
    spec = importlib.util.find_spec(f"{cli.rpartition('.')[0]}.__main__") if "." in cli else None
    return spec.origin if spec and spec.origin else cli


def _step(cli: str, args: list[str], log: str | None = None) -> None:
    """In the forked process: one command line's main, its return value the exit code, its output appended to
    `log` if given. The start method goes back to the platform's default, as in a new interpreter (a forked
    child inherits "forkserver", and DataLoader workers started that way would import torch again). A parent's
    Ctrl-C that comes before the command line's handlers is kept for them (graspdata.interrupts.defer_relay)."""
    defer_relay()
    if log is not None:
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
        for stream in (sys.stdout, sys.stderr):  # the log fills as the step runs
            if hasattr(stream, "reconfigure"):
                stream.reconfigure(line_buffering=True)
    multiprocessing.set_start_method(None, force=True)
    sys.argv = [_program(cli), *args]
    raise SystemExit(importlib.import_module(cli).main(args))


def _shell_code(exitcode: int) -> int:
    """A process's exit code as a shell reports it: 128 + N for one killed by signal N."""
    return exitcode if exitcode >= 0 else 128 - exitcode


class Step:
    """One running command: a forked process, or off Linux a new interpreter."""

    def __init__(self, process: multiprocessing.process.BaseProcess | subprocess.Popen) -> None:
        self.process = process

    def poll(self) -> int | None:
        """The exit code as a shell reports it, or None while it runs."""
        if isinstance(self.process, subprocess.Popen):
            code = self.process.poll()
            return None if code is None else _shell_code(code)
        return None if self.process.exitcode is None else _shell_code(self.process.exitcode)

    def join(self, timeout: float | None = None) -> None:
        """Wait until it ends, or `timeout` seconds."""
        if isinstance(self.process, subprocess.Popen):
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout)
        else:
            self.process.join(timeout)

    def wait(self) -> int:
        self.join()
        code = self.poll()
        assert code is not None
        return code

    def interrupt(self) -> None:
        """Pass Ctrl-C on (graspdata.interrupts.RELAY): a graspkit command takes it as its Ctrl-C unless it had
        the terminal's already. Nothing where there is no relay signal (Windows)."""
        if RELAY is not None and self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.process.pid, RELAY)

    def stop(self, grace_s: float) -> None:
        """With a grace (after Ctrl-C): pass it on and let the step stop by itself for `grace_s`. Then end it:
        SIGTERM (a graspkit command then removes its unfinished outputs and ends its workers), SIGKILL after
        KILL_AFTER_S."""
        try:
            if grace_s > 0:
                self.interrupt()
            self.join(grace_s)
        finally:  # interrupted again while it had its grace: it is ended all the same
            if self.poll() is None:
                self.process.terminate()
                self.join(KILL_AFTER_S)
            if self.poll() is None:
                self.process.kill()
                self.join()


class Steps:
    """Runs or starts `python -m <module> <args>` for the modules named in `clis`."""

    def __init__(
        self, clis: dict[str, str] = CLIS, preload: tuple[str, ...] = TASKS, grace_s: float = GRACE_S
    ) -> None:
        self.clis, self.grace_s = clis, grace_s
        self.context = None
        if sys.platform.startswith("linux"):
            self.context = multiprocessing.get_context("forkserver")
            self.context.set_forkserver_preload([*clis.values(), *preload])

    @staticmethod
    def shown(module: str) -> str:
        """The command a user would type for `module`."""
        return SHOWN.get(module, module)

    def start(self, module: str, args: list[str], log: Path | None = None) -> Step:
        """The command started, its output appended to `log` if given (else this process's)."""
        sys.stdout.flush()
        sys.stderr.flush()
        cli = self.clis[module]
        if self.context is None:  # the same _step in a new interpreter
            code = "import sys; from evaluate.steps import _step; _step(sys.argv[1], sys.argv[2:])"
            if log is None:
                return Step(subprocess.Popen([sys.executable, "-c", code, cli, *args]))
            with open(log, "ab") as out:
                return Step(
                    subprocess.Popen([sys.executable, "-c", code, cli, *args], stdout=out, stderr=out)
                )
        target = (cli, args) if log is None else (cli, args, str(log))
        process = self.context.Process(target=_step, args=target, name=f"{module} step")
        process.start()
        return Step(process)

    def run(self, module: str, args: list[str], log: Path | None = None) -> int:
        step = self.start(module, args, log)
        try:
            return step.wait()
        except BaseException as stopped:  # Ctrl-C: passed on, with a grace; anything else ends it now
            step.stop(self.grace_s if isinstance(stopped, KeyboardInterrupt) else 0)
            raise
