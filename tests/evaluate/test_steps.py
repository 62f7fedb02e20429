"""evaluate.steps: the demo's commands, each in a process forked from one that imported them; nothing one step
changes reaches the next, and exit codes come back."""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from evaluate.steps import CLIS, TASKS, Steps, _program
from tests.processes import wait_for_pids

CLI = {"test": "tests.evaluate.stepcli"}
COMMAND = {"test": "tests.evaluate.stepcommand"}  # as a graspkit command line


def test_a_step_starts_from_a_fresh_state_whatever_the_one_before_changed(tmp_path):
    steps = Steps(CLI, preload=())
    assert steps.run("test", ["read", str(tmp_path / "before.json")]) == 0
    assert steps.run("test", ["set"]) == 0
    assert steps.run("test", ["read", str(tmp_path / "after.json")]) == 0
    before, after = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("before", "after"))
    assert after == {**before, "argv": ["read", str(tmp_path / "after.json")]}
    assert after["changed"] == [] and after["deterministic"] is False
    fresh = subprocess.run([sys.executable, "-c", "import multiprocessing as m; print(m.get_start_method())"],
                           capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    assert after["start_method"] == fresh  # DataLoader workers start as in a new interpreter


@pytest.mark.parametrize("forked", [True, False], ids=["forked", "new interpreter"])
def test_exit_codes_come_back_as_a_shell_reports_them(forked):
    steps = Steps(CLI, preload=())
    if not forked:
        steps.context = None  # as off Linux
    assert steps.run("test", ["exit", "2"]) == 2
    assert steps.run("test", ["raise"]) == 1  # an uncaught exception, as python -m would exit
    assert steps.run("test", ["kill"]) == 128 + 9  # killed by SIGKILL


def test_what_the_server_preloads_imports_and_runs_record_the_program_python_m_would():
    for name in (
        *CLIS.values(),
        *TASKS,
    ):  # a wrong name would only be skipped by the forkserver, and cost time
        importlib.import_module(name)
    assert _program("train.cli").endswith("train/__main__.py")
    assert _program("tests.evaluate.stepcli") == "tests.evaluate.stepcli"  # no __main__: the module's name


def test_without_a_forkserver_each_step_is_a_new_interpreter(tmp_path):
    steps = Steps(CLI, preload=())
    steps.context = None  # as off Linux
    assert steps.run("test", ["exit", "3"]) == 3
    assert steps.run("test", ["read", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["changed"] == []


def test_ctrl_c_of_the_demo_ends_a_step_that_does_not_stop_by_itself(tmp_path):
    """SIGINT to the parent alone (kill -INT, not a terminal's Ctrl-C): after the grace the step is terminated
    and the parent ends; nothing is left running."""
    pid_file = tmp_path / "pid"
    script = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "  # xdist's workers ignore it
              "from evaluate.steps import Steps; "
              f"Steps({CLI!r}, preload=(), grace_s=1).run('test', ['sleep', {str(pid_file)!r}])")  # fmt: skip
    parent = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
    wait_for_pids(pid_file)
    parent.send_signal(signal.SIGINT)
    assert parent.wait(timeout=30) != 0 and "KeyboardInterrupt" in parent.stderr.read()
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)  # the step is gone


@contextlib.contextmanager
def _parent(tmp_path, session: bool) -> Iterator[tuple[subprocess.Popen, Path, Path]]:
    """A parent running one `until-int` step as a graspkit command (its SIGINT handling), with a grace longer
    than the tests wait: a step that is not passed the Ctrl-C would still be sleeping. Killed at the end."""
    pid_file, mark = tmp_path / "pid", tmp_path / "mark"
    script = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "  # xdist's workers ignore it
              "from evaluate.steps import Steps; "
              f"Steps({COMMAND!r}, preload=(), grace_s=60).run('test', ['until-int', {str(pid_file)!r}, {str(mark)!r}])")  # fmt: skip
    parent = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True,
                              start_new_session=session)  # fmt: skip
    try:
        wait_for_pids(pid_file)
        yield parent, pid_file, mark
    finally:
        parent.kill()
        parent.wait()
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(pid_file.read_text()), signal.SIGKILL)


def test_ctrl_c_sent_to_the_parent_alone_is_passed_on_and_the_step_stops_by_itself(tmp_path):
    with _parent(tmp_path, session=False) as (parent, pid_file, mark):
        parent.send_signal(signal.SIGINT)  # kill -INT PID: the step itself gets nothing from outside
        assert parent.wait(timeout=30) != 0 and "KeyboardInterrupt" in parent.stderr.read()
        assert (
            mark.read_text() == "stopped\n"
        )  # its own cleanup ran to the end: not terminated after the grace
        with pytest.raises(ProcessLookupError):
            os.kill(int(pid_file.read_text()), 0)


def test_a_terminals_ctrl_c_and_the_parents_relay_of_it_stop_the_step_once(tmp_path):
    """The whole process group gets SIGINT and the parent passes it on during the step's cleanup (of 1.2 s): the
    relay is ignored, and the cleanup is not cut short."""
    with _parent(tmp_path, session=True) as (parent, pid_file, mark):
        os.killpg(parent.pid, signal.SIGINT)  # a terminal's Ctrl-C
        assert parent.wait(timeout=30) != 0
        assert mark.read_text() == "stopped\n"
        with pytest.raises(ProcessLookupError):
            os.kill(int(pid_file.read_text()), 0)
