"""One BLAS thread for graspkit's numpy work.

Its matrices are small (support fits, 3x3 solves), so more BLAS threads gain nothing, and OpenBLAS's idle
workers spin for a while after each call: on a 2-core CPU they take a core from torch, whose own thread pool
then runs the convolutions at half speed (the detector's backbone took 1.8x as long inside the cascade as on
its own; docs/evaluate.md, "Speed"). torch's BLAS runs on torch's threads and is not affected.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from threadpoolctl import ThreadpoolController, threadpool_info

VARIABLE = "OPENBLAS_NUM_THREADS"

P = ParamSpec("P")
R = TypeVar("R")


def one_blas_thread() -> None:
    """Process-wide, for the command lines, unless the user set OPENBLAS_NUM_THREADS: the BLAS libraries
    loaded now at once, and through the environment those loaded later and every child process."""
    if VARIABLE in os.environ:
        return
    os.environ[VARIABLE] = "1"
    ThreadpoolController().limit(limits=1, user_api="blas")


def blas_threads() -> int | None:
    """The most threads a loaded BLAS library may use now (None: none is loaded), for a run's record."""
    counts = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    return max(counts) if counts else None


def single_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """Run `fn` with one BLAS thread (the inference entry points, also when used as a library)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with _controller().limit(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper


_controllers: dict[int, ThreadpoolController] = {}


def _controller() -> ThreadpoolController:
    """The BLAS libraries loaded now. Finding them takes milliseconds, so the list is kept until a module is
    imported (which may load another BLAS)."""
    key = len(sys.modules)
    if key not in _controllers:
        _controllers.clear()
        _controllers[key] = ThreadpoolController()
    return _controllers[key]
