"""graspdata.interrupts: Ctrl-C counted once per interruption, whether the terminal, a parent passing it on, or
both sent it."""

from __future__ import annotations

import os
import signal
from types import SimpleNamespace

import pytest

from graspdata import interrupts
from graspdata.interrupts import REPEAT_S, Interruption, interrupted_once
from train.engine import Trainer


@pytest.fixture
def clock(monkeypatch):
    """A fresh process record and a clock the test sets."""
    now = SimpleNamespace(t=100.0)
    monkeypatch.setattr(interrupts.time, "monotonic", lambda: now.t)
    monkeypatch.setattr(interrupts, "TAKEN", Interruption())
    return now


@pytest.fixture
def default_sigint():
    """SIGINT as in a command started from a shell (xdist's workers ignore it)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_repeat_within_the_window_is_the_same_interruption_and_one_after_it_a_new_one(clock):
    seen = Interruption()
    assert seen.new()
    clock.t += REPEAT_S / 2
    assert not seen.new()
    clock.t += REPEAT_S * 0.6  # 1.1 windows after the first: the repeats did not extend the window
    assert seen.new()


def test_within_the_block_sigint_raises_once_per_interruption(clock, default_sigint):
    with interrupted_once():  # os.kill runs the Python handler before it returns
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)  # the parent's repeat, a moment later: nothing
        clock.t += 2 * REPEAT_S
        with pytest.raises(KeyboardInterrupt):  # the user's second Ctrl-C
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler  # the process is ending: kept


def test_the_handler_is_given_back_when_no_ctrl_c_came_and_an_ignored_sigint_is_left_ignored(clock):
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with interrupted_once():
            assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with interrupted_once():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # a background job of a script
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_training_run_stops_after_its_step_at_the_first_ctrl_c_ignores_its_repeat_and_not_a_second(clock):
    run = SimpleNamespace(_stop=False)
    Trainer._request_stop(run, signal.SIGINT, None)
    assert run._stop
    clock.t += REPEAT_S / 2
    Trainer._request_stop(
        run, signal.SIGINT, None
    )  # the parent's repeat: the step still ends with a checkpoint
    clock.t += REPEAT_S
    with pytest.raises(KeyboardInterrupt):
        Trainer._request_stop(run, signal.SIGINT, None)
