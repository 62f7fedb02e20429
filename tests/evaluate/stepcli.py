"""A command line for tests/evaluate/test_steps.py and test_schedule.py: `read FILE` writes what the process
holds, `set` changes it, `exit N` returns N, `exit-after FILE N` returns N once FILE holds something, `kill` ends
the process by SIGKILL, `sleep FILE` writes its pid to FILE and sleeps, `pool FILE` does so in a worker pool's
process (forkserver, as graspkit's pools) while it sleeps too, `raise` raises, `until-int FILE MARK` writes its
pid to FILE and sleeps until Ctrl-C, then appends "stopped" to MARK after a cleanup of 1.2 s and raises
KeyboardInterrupt, `stamp FILE S` appends its start and end times to FILE around S seconds of sleep and says so
on stdout and stderr. `command` runs it as a graspkit command line (graspdata.commandline.run: its SIGTERM and
SIGINT handling)."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import sys
import time

import torch

CHANGED: list[str] = []  # a module global a step changes


def main(args: list[str]) -> int:
    what = args[0]
    if what == "read":
        state = {"changed": CHANGED, "threads": torch.get_num_threads(),
                 "deterministic": torch.are_deterministic_algorithms_enabled(),
                 "start_method": multiprocessing.get_start_method(), "argv": sys.argv[1:]}  # fmt: skip
        with open(args[1], "w") as f:
            json.dump(state, f)
    elif what == "set":
        CHANGED.append("set")
        torch.set_num_threads(torch.get_num_threads() + 1)
        torch.use_deterministic_algorithms(True)
    elif what == "exit":
        return int(args[1])
    elif what == "exit-after":
        while not (os.path.isfile(args[1]) and os.path.getsize(args[1])):
            time.sleep(0.01)
        return int(args[2])
    elif what == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    elif what == "sleep":
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a step that does not stop by itself
        signal.signal(signal.SIGUSR1, signal.SIG_IGN)  # nor when its parent passes Ctrl-C on
        with open(args[1], "w") as f:
            f.write(str(os.getpid()))
        time.sleep(60)
    elif what == "until-int":
        with open(args[1], "w") as f:
            f.write(str(os.getpid()))
        try:
            time.sleep(60)
        except KeyboardInterrupt:
            time.sleep(
                1.2
            )  # a cleanup, which the parent's Ctrl-C passed on, however late, must not cut short
            with open(args[2], "a") as f:
                f.write("stopped\n")
            raise
    elif what == "pool":
        with multiprocessing.get_context("forkserver").Pool(1) as pool:
            pool.apply_async(write_pid_and_sleep, (args[1],))
            time.sleep(60)
    elif what == "stamp":
        began = time.time()
        time.sleep(float(args[2]))
        with open(args[1], "a") as f:
            f.write(f"{began} {time.time()}\n")
        print("stamped", args[1])
        print("to stderr", file=sys.stderr)
    else:
        raise RuntimeError(what)
    return 0


def write_pid_and_sleep(path: str) -> None:
    with open(path, "w") as f:
        f.write(str(os.getpid()))
    time.sleep(60)


def command(args: list[str]) -> int:
    """main as a graspkit command line: `python -c` a script that calls this, or a Steps CLI of its module."""
    from graspdata.commandline import run

    def parser() -> argparse.ArgumentParser:
        p = argparse.ArgumentParser(prog="stepcli")
        p.add_argument("args", nargs="+")
        p.set_defaults(func=lambda a: main(a.args))
        return p

    return run("stepcli", parser, args)
