"""graspdata.interrupts: a parent's Ctrl-C passed on (RELAY) counts only where the terminal's did not come first;
a second SIGINT is still the user's second Ctrl-C."""

from __future__ import annotations

import argparse
import os
import signal
from types import SimpleNamespace

import pytest

from graspdata.commandline import run
from graspdata.interrupts import RELAY, defer_relay, held, interrupted_once
from train.engine import Trainer


@pytest.fixture
def fresh():
    """SIGINT as in a command started from a shell (xdist's workers ignore it); the autouse fixture of
    tests/conftest.py gives a process that has taken no Ctrl-C and puts the handlers back."""
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _send(sig: int) -> None:
    os.kill(os.getpid(), sig)  # the Python handler runs before os.kill returns


def test_the_terminals_ctrl_c_first_then_the_relay_is_ignored_and_a_second_ctrl_c_raises(fresh):
    with interrupted_once():
        with pytest.raises(KeyboardInterrupt):
            _send(signal.SIGINT)
        _send(RELAY)  # the parent's, however late: nothing
        with pytest.raises(KeyboardInterrupt):  # the user's second Ctrl-C
            _send(signal.SIGINT)
    assert (
        signal.getsignal(RELAY) is not signal.SIG_DFL
    )  # the process is ending: a late relay must not end it


def test_the_relay_alone_is_the_ctrl_c_of_a_step_whose_parent_alone_got_it(fresh):
    with interrupted_once():
        with pytest.raises(KeyboardInterrupt):
            _send(RELAY)
        _send(RELAY)


def test_the_handlers_are_given_back_when_no_ctrl_c_came_and_an_ignored_sigint_stays_ignored(fresh):
    relay_before = signal.getsignal(RELAY)
    with interrupted_once():
        assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(RELAY) is relay_before
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with interrupted_once():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # a background job of a script


def test_a_training_run_stops_after_its_step_at_the_terminals_ctrl_c_ignores_the_relay_and_not_a_second(
    fresh,
):
    run = SimpleNamespace(_stop=False)
    Trainer._request_stop(run, signal.SIGINT, None)
    Trainer._relayed(run, RELAY, None)  # the parent's: ignored, the step still ends with a checkpoint
    assert run._stop
    with pytest.raises(KeyboardInterrupt):
        Trainer._request_stop(run, signal.SIGINT, None)


def test_a_training_run_whose_parent_alone_got_ctrl_c_stops_after_its_step_however_often_relayed(fresh):
    run = SimpleNamespace(_stop=False)
    Trainer._relayed(run, RELAY, None)
    assert run._stop
    Trainer._relayed(run, RELAY, None)  # a second relay never stops a run at once


def test_a_relay_in_a_steps_first_milliseconds_is_kept_for_the_command_line_which_then_stops_at_once(
    fresh, capsys
):
    ran: list[int] = []
    parser = argparse.ArgumentParser(prog="x")
    parser.set_defaults(func=lambda args: ran.append(1))
    defer_relay()  # as evaluate.steps does first in the forked step
    _send(RELAY)  # before the command line's handlers: kept, not the end of the process
    assert run("x", lambda: parser, []) == 130 and not ran
    assert "interrupted" in capsys.readouterr().err


def test_held_delivers_each_signal_at_the_blocks_end_strongest_first_until_a_handler_raises(fresh):
    seen = []
    signal.signal(RELAY, lambda signum, frame: seen.append("relay"))
    signal.signal(signal.SIGTERM, lambda signum, frame: seen.append("term"))
    reached = []
    with pytest.raises(KeyboardInterrupt), held():
        _send(RELAY)
        _send(signal.SIGINT)
        _send(signal.SIGINT)
        _send(signal.SIGTERM)
        reached.append(True)  # nothing raised within the block
        assert seen == []
    assert reached == [True] and seen == ["term"]  # SIGTERM's handler, then Ctrl-C raised: the relay dropped
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_held_raises_the_strongest_when_its_handler_raises(fresh):
    class Terminated(BaseException):
        pass

    def terminated(signum, frame):
        raise Terminated

    signal.signal(signal.SIGTERM, terminated)
    with pytest.raises(Terminated), held():
        _send(
            signal.SIGINT
        )  # a Ctrl-C first, then SIGTERM: SIGTERM wins (the demo then ends its steps at once)
        _send(signal.SIGTERM)


def test_held_leaves_an_ignored_signal_ignored(fresh):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a background job of a script
    with held():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # a process started here inherits it
        _send(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_held_without_a_signal_changes_nothing(fresh):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, RELAY)}
    with held():
        pass
    assert {s: signal.getsignal(s) for s in before} == before


def test_held_delivers_after_an_exception_within_the_block_and_puts_the_handlers_back(fresh):
    with pytest.raises(KeyboardInterrupt) as raised, held():
        _send(signal.SIGINT)
        raise ValueError("the block failed")
    assert isinstance(raised.value.__context__, ValueError)  # both are seen
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
