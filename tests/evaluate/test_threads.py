"""One BLAS thread for the process (the command lines; Cascade and Peer when made), unless the user set it."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from threadpoolctl import threadpool_limits

from graspdata.threads import VARIABLE

PROBE = """
import json, os
import numpy, torch
from threadpoolctl import threadpool_info, threadpool_limits
threadpool_limits(2, user_api="blas")  # as OpenBLAS starts on a 2-core machine, whatever this one has
torch.set_num_threads(2)
{call}
import scipy.linalg  # a BLAS loaded afterwards (its own OpenBLAS where wheels bundle one) reads the environment
libs = [i for i in threadpool_info() if i["user_api"] == "blas"]
print(json.dumps({{"env": os.environ.get("{var}"), "threads": [i["num_threads"] for i in libs],
                  "files": len({{i["filepath"] for i in libs}}), "torch": torch.get_num_threads()}}))
"""


def probe(call: str, **env: str) -> dict:
    """Run `call` in a fresh interpreter without the variable (plus `env`); what the BLAS libraries have after."""
    base = {k: v for k, v in os.environ.items() if k != VARIABLE}
    code = PROBE.format(call=call, var=VARIABLE)
    out = subprocess.run(
        [sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


RUN = (
    "import argparse\n"
    "from graspdata.commandline import run\n"
    "def parser():\n"
    "    p = argparse.ArgumentParser(); p.set_defaults(func=lambda a: 0); return p\n"
    "run('probe', parser, [])"
)


def test_a_command_line_gives_every_blas_library_one_thread_and_leaves_torchs():
    got = probe(RUN)
    assert got["env"] == "1" and got["threads"] and set(got["threads"]) == {1}
    assert got["torch"] == 2


def test_a_blas_loaded_after_the_command_line_started_gets_one_thread_too():
    got = probe(RUN)
    if got["files"] < 2:
        pytest.skip("scipy shares numpy's BLAS here")
    assert got["threads"] == [1, 1]


def test_a_users_setting_is_left_alone():
    got = probe(RUN, **{VARIABLE: "2"})
    assert got["env"] == "2" and set(got["threads"]) == {2}


def test_making_a_cascade_or_a_peer_gives_one_blas_thread(tiny):
    for cls, path in (("Cascade", tiny.bundle), ("Peer", tiny.peer)):
        module = "evaluate.cascade" if cls == "Cascade" else "evaluate.peers"
        got = probe(f"from {module} import {cls}\n{cls}.from_bundle({str(path)!r})")
        assert got["env"] == "1" and set(got["threads"]) == {1}, cls


def test_a_runs_environment_records_the_blas_threads():
    from train.runs import environment

    for n in (2, 1):
        with threadpool_limits(n, user_api="blas"):
            assert environment()["blas_threads"] == n


def test_the_annotators_command_line_gives_one_blas_thread(tmp_path):
    call = (
        "import annotate.cli as cli\n"
        "cli.serve = lambda args: 0  # everything before the server starts\n"
        f"cli.main([{str(tmp_path / 'x.h5')!r}])"
    )
    got = probe(call)
    assert got["env"] == "1" and set(got["threads"]) == {1}
