"""One BLAS thread for graspkit's numpy work.

Its matrices are small (support fits, 3x3 solves), and OpenBLAS's idle workers spin for a while after each call:
on a 2-core CPU they take a core from torch, whose own thread pool then runs the convolutions at half speed (the
detector's backbone took 1.9x as long inside the cascade as on its own; docs/evaluate.md, "One BLAS thread").
torch's BLAS runs on torch's threads and is not affected.
"""

from __future__ import annotations

import os

import threadpoolctl
from threadpoolctl import ThreadpoolController, threadpool_info

VARIABLE = "OPENBLAS_NUM_THREADS"


def one_blas_thread() -> None:
    """One thread for the BLAS libraries of the process (the command lines, and a Cascade or Peer when one is
    made), unless the user set OPENBLAS_NUM_THREADS: those loaded now at once, and through that variable the
    OpenBLAS copies loaded later and in every child process. torch's threads are left as they are."""
    if VARIABLE in os.environ:
        return
    os.environ[VARIABLE] = "1"
    ThreadpoolController().select(user_api="blas").limit(limits=1)
    # threadpoolctl >= 3.8 makes this thread the one that may set OpenBLAS's threads until a `with` block of its
    # own ends; give that up, so that a user's threadpool_limits in another thread still works
    controller = getattr(threadpoolctl, "OpenBLASController", None)
    if hasattr(controller, "clear_controlling_thread"):
        controller.clear_controlling_thread()


def blas_threads() -> int | None:
    """The most threads a loaded BLAS library may use now (None: none is loaded), for a run's record."""
    counts = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    return max(counts) if counts else None
