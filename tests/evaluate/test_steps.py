"""evaluate.steps: the demo's commands, each in a process forked from one that imported them; nothing one step
changes reaches the next, and exit codes come back."""

from __future__ import annotations

import json
import subprocess
import sys

from evaluate.steps import Steps

CLI = {"test": "tests.evaluate.stepcli"}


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


def test_exit_codes_come_back():
    steps = Steps(CLI, preload=())
    assert steps.run("test", ["exit", "2"]) == 2
    assert steps.run("test", ["raise"]) == 1  # an uncaught exception, as python -m would exit


def test_without_a_forkserver_each_step_is_a_new_interpreter(tmp_path):
    steps = Steps(CLI, preload=())
    steps.context = None  # as on a platform without one
    assert steps.run("test", ["exit", "3"]) == 3
    assert steps.run("test", ["read", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["changed"] == []
