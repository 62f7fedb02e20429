"""A command line for tests/evaluate/test_steps.py and test_schedule.py: `read FILE` writes what the process
holds, `set` changes it, `exit N` returns N, `exit-after FILE N` returns N once FILE holds something, `kill` ends
the process by SIGKILL, `sleep FILE` writes its pid to FILE and sleeps, `raise` raises, `stamp FILE S` appends its
start and end times to FILE around S seconds of sleep and says so on stdout and stderr."""

from __future__ import annotations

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
        with open(args[1], "w") as f:
            f.write(str(os.getpid()))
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
