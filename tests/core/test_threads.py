"""One BLAS thread: process-wide for the command lines (unless the user set it), scoped for inference calls."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from threadpoolctl import threadpool_info, threadpool_limits

from graspdata.threads import VARIABLE, single_blas_thread

PROBE = """
import json, os, sys
import numpy
from threadpoolctl import threadpool_info, threadpool_limits
threadpool_limits(2, user_api="blas")  # as OpenBLAS starts on a 2-core machine, whatever this one has
{call}
import scipy.linalg  # an OpenBLAS loaded after the limit reads the environment
print(json.dumps({{"env": os.environ.get("{var}"),
                  "threads": [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]}}))
"""


def _probe(call: str, env: dict[str, str]) -> dict:
    code = PROBE.format(call=call, var=VARIABLE)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != VARIABLE}
    return {**env, **extra}


def test_command_line_run_gives_every_blas_library_one_thread():
    call = (
        "import argparse\n"
        "from graspdata.commandline import run\n"
        "def parser():\n"
        "    p = argparse.ArgumentParser(); p.set_defaults(func=lambda a: 0); return p\n"
        "run('probe', parser, [])"
    )
    got = _probe(call, _env())
    assert got["env"] == "1"
    assert len(got["threads"]) >= 2 and set(got["threads"]) == {1}  # numpy's and scipy's OpenBLAS


def test_a_users_setting_is_left_alone():
    got = _probe("from graspdata.threads import one_blas_thread; one_blas_thread()", _env(**{VARIABLE: "2"}))
    assert got["env"] == "2"
    assert 2 in got["threads"]


def _blas_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_an_inference_call_runs_with_one_blas_thread_and_restores_it():
    @single_blas_thread
    def inside(x: int) -> tuple[int, list[int]]:
        """Doc."""
        return x + 1, _blas_threads()

    with threadpool_limits(2, user_api="blas"):
        result, during = inside(1)
        assert _blas_threads() and set(_blas_threads()) == {2}
    assert result == 2 and during and set(during) == {1}
    assert inside.__doc__ == "Doc."


def test_a_blas_loaded_after_the_first_call_is_limited_too():
    code = (
        "import json, numpy\n"
        "from threadpoolctl import threadpool_info, threadpool_limits\n"
        "from graspdata.threads import single_blas_thread\n"
        "threadpool_limits(2, user_api='blas')\n"
        "probe = single_blas_thread(lambda: [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'])\n"
        "first = probe()\n"
        "import scipy.linalg\n"
        "threadpool_limits(2, user_api='blas')\n"
        "print(json.dumps([first, probe()]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, check=True)
    first, second = json.loads(out.stdout)
    assert first == [1] and second == [1, 1]


def test_a_runs_environment_records_the_blas_threads():
    from train.runs import environment

    for n in (2, 1):
        with threadpool_limits(n, user_api="blas"):
            assert environment()["blas_threads"] == n
