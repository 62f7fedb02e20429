"""Ctrl-C counted once per interruption.

A terminal's Ctrl-C reaches its whole process group, but `kill -INT PID` or a job scheduler reaches one process.
So a parent that runs graspkit commands as steps (the demo, crossval) passes its Ctrl-C on to them
(evaluate.steps), and a step may then get it twice: from the terminal and from its parent, a moment apart. A
SIGINT within REPEAT_S of the one taken before is that same interruption and is ignored; one later is the user's
second Ctrl-C (a training run stops at once on it, without finishing its step).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator

REPEAT_S = 1.0


class Interruption:
    """Tells a new Ctrl-C from the repeat of the last one taken."""

    def __init__(self) -> None:
        self.taken: float | None = None

    def new(self) -> bool:
        """Whether a SIGINT arriving now is a new interruption (and take it if so)."""
        now = time.monotonic()
        if self.taken is not None and now - self.taken < REPEAT_S:
            return False
        self.taken = now
        return True


TAKEN = Interruption()  # the process's: the command line's handler and a training run's share it


@contextlib.contextmanager
def interrupted_once() -> Iterator[None]:
    """Within the block SIGINT raises KeyboardInterrupt once per interruption; afterwards the previous handler,
    unless an interruption was taken (the process is ending: a repeat must not cut its exit short).
    Where SIGINT is ignored (a background job of a script) or handled otherwise, or off the main thread, it is
    left as it is."""
    main = threading.current_thread() is threading.main_thread()
    if not main or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    before = TAKEN.taken

    def handler(signum: int, frame: object) -> None:
        if TAKEN.new():
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        if TAKEN.taken == before:
            signal.signal(signal.SIGINT, signal.default_int_handler)
