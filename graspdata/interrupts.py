"""Ctrl-C passed on from a parent to the graspkit commands it runs as steps.

A terminal's Ctrl-C (SIGINT) reaches its whole process group, but `kill -INT PID` or a job scheduler reaches one
process. So a parent that runs steps (the demo, crossval) passes its Ctrl-C on to them (evaluate.steps) as RELAY
(SIGUSR1): a step not interrupted yet takes it as its Ctrl-C, and one that had the terminal's already ignores
it, however late it comes. A second SIGINT is still the user's second Ctrl-C (a training run then stops at once,
without finishing its step). A relay that reaches a step before its command line has installed these handlers
is kept for them (`defer_relay`, `raise_if_relayed`). Where there is no SIGUSR1 (Windows) nothing is passed on.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

RELAY: signal.Signals | None = getattr(signal, "SIGUSR1", None)


class Interruption:
    """Whether the process has taken a Ctrl-C (its own or a parent's)."""

    def __init__(self) -> None:
        self.count = 0  # how many SIGINTs and relays were taken

    @property
    def taken(self) -> bool:
        return self.count > 0

    def take(self) -> bool:
        """Take an interruption; whether it is the first."""
        self.count += 1
        return self.count == 1


TAKEN = Interruption()  # the process's: the command line's handlers and a training run's share it


EARLY: list[bool] = []  # a relay that came before the command line's handlers (`defer_relay`)


def defer_relay() -> None:
    """From a step's first instruction (evaluate.steps) until `interrupted_once` takes over, keep a relay for
    `raise_if_relayed` instead of dying by SIGUSR1's default action."""
    if RELAY is not None:
        signal.signal(RELAY, lambda signum, frame: EARLY.append(True))


def raise_if_relayed() -> None:
    """Raise KeyboardInterrupt where a relay came before the command line's handlers did (and none was taken)."""
    if EARLY and TAKEN.take():
        raise KeyboardInterrupt


def _sigint(signum: int, frame: object) -> None:
    TAKEN.take()
    raise KeyboardInterrupt


def _relayed(signum: int, frame: object) -> None:
    if TAKEN.take():
        raise KeyboardInterrupt


@contextlib.contextmanager
def interrupted_once() -> Iterator[None]:
    """Within the block SIGINT raises KeyboardInterrupt, and so does a parent's RELAY unless a Ctrl-C was taken
    already; afterwards the previous handlers, unless an interruption was taken (the process is ending: a late
    relay must not end it otherwise). A SIGINT that is ignored (a background job of a script) or handled
    otherwise stays so; off the main thread nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    own_sigint = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, RELAY) if s is not None}
    count = TAKEN.count
    if own_sigint:
        signal.signal(signal.SIGINT, _sigint)
    if RELAY is not None:
        signal.signal(RELAY, _relayed)
    try:
        yield
    finally:
        if TAKEN.count == count:  # none taken within the block
            for sig, handler in before.items():
                signal.signal(sig, handler)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """SIGTERM, SIGINT and the relay held back within the block and delivered at its end to the handlers the block
    found: a parent registers a step it starts before an interruption can stop it (evaluate.schedule.Lanes).
    Each held signal is delivered once, the strongest first (SIGTERM, then SIGINT, then the relay), until a handler
    raises: that exception ends the block and the weaker ones are dropped (two Ctrl-Cs held count as one). A signal
    that is ignored, or whose handler was not set from Python, is left alone, so a process started within inherits
    it as before; off the main thread nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: set[int] = set()
    order = [s for s in (signal.SIGTERM, signal.SIGINT, RELAY) if s is not None]
    kept = [s for s in order if signal.getsignal(s) not in (signal.SIG_IGN, None)]
    before = {s: signal.signal(s, lambda signum, frame: came.add(signum)) for s in kept}
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
        for sig in order:
            if sig in came:
                signal.raise_signal(sig)
