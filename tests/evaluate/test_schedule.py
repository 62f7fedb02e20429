"""evaluate.schedule: the demo's training runs side by side, each after the runs it needs, each into its own
log; a failure or Ctrl-C stops the rest."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from evaluate import demo, schedule
from evaluate.schedule import Job, JobFailed, Lanes, check
from evaluate.steps import Steps
from tests.processes import ends, wait_for_pids

CLI = {"test": "tests.evaluate.stepcli"}


def _lanes(tmp_path, lanes: int, lines: list[str] | None = None) -> Lanes:
    echo = lines.append if lines is not None else lambda line: None
    return Lanes(Steps(CLI, preload=()), lanes, tmp_path / "logs", echo=echo)


def _stamp(tmp_path, name: str, seconds: float, after: tuple[str, ...] = ()) -> Job:
    return Job(name, "test", ("stamp", str(tmp_path / f"{name}.t"), str(seconds)), after)


def _times(tmp_path, name: str) -> tuple[float, float]:
    began, ended = (float(x) for x in (tmp_path / f"{name}.t").read_text().split())
    return began, ended


def test_independent_jobs_run_side_by_side_and_a_job_waits_for_those_it_comes_after(tmp_path):
    jobs = [_stamp(tmp_path, "a", 1.0), _stamp(tmp_path, "b", 0.0, after=("a",)), _stamp(tmp_path, "c", 0.0)]
    _lanes(tmp_path, 2).run(jobs)
    a, b, c = (_times(tmp_path, n) for n in "abc")
    assert c[1] < a[1]  # c did not wait for a: the second lane took it while b waited
    assert b[0] >= a[1]  # b only after a ended


def test_one_lane_runs_the_jobs_one_after_another_in_list_order(tmp_path):
    _lanes(tmp_path, 1).run(
        [_stamp(tmp_path, "a", 0.3), _stamp(tmp_path, "b", 0.0), _stamp(tmp_path, "c", 0.0)]
    )
    a, b, c = (_times(tmp_path, n) for n in "abc")
    assert a[1] <= b[0] and b[1] <= c[0]


@pytest.mark.parametrize("forked", [True, False], ids=["forked", "new interpreter"])
def test_each_job_writes_its_output_into_its_log_and_the_echo_names_it(tmp_path, capfd, forked):
    lines: list[str] = []
    lanes = _lanes(tmp_path, 2, lines)
    if not forked:
        lanes.steps.context = None  # as off Linux
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "a.log").write_text("an earlier run's output\n")
    lanes.run([_stamp(tmp_path, "a", 0.0)])
    log = (tmp_path / "logs" / "a.log").read_text()
    earlier, _, this = log.partition("\n\n")  # an earlier start's output is kept above this start's
    assert earlier == "an earlier run's output"
    header, *output = this.splitlines()
    assert re.fullmatch(r"\[\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00\] \$ test stamp .*", header)
    assert output[0].startswith("stamped") and "to stderr" in output
    assert "stamped" not in capfd.readouterr().out
    assert lines[0].startswith("$ test stamp") and lines[0].endswith(str(tmp_path / "logs" / "a.log"))
    assert lines[1].startswith("  a finished in")


def test_a_failed_jobs_echoed_tail_is_its_own_output_not_an_earlier_starts(tmp_path):
    lines: list[str] = []
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "broken.log").write_text("an earlier run's output\n")
    with pytest.raises(JobFailed):
        _lanes(tmp_path, 1, lines).run([Job("broken", "test", ("raise",))])
    tail = [line for line in lines if line.startswith("  | ")]
    assert tail and any("RuntimeError" in line for line in tail)
    assert not any("earlier" in line or "$ test" in line for line in tail)
    assert (tmp_path / "logs" / "broken.log").read_text().startswith("an earlier run's output\n\n[")


def test_a_job_that_cannot_start_stops_the_running_ones(tmp_path, monkeypatch):
    pid_file = tmp_path / "pid"
    lanes = _lanes(tmp_path, 2)
    start = lanes.steps.start

    def second_fails(module, args, log=None):
        if args[0] == "exit":
            while not (pid_file.is_file() and pid_file.read_text()):
                time.sleep(0.01)
            raise OSError("fork: out of memory")
        return start(module, args, log)

    monkeypatch.setattr(lanes.steps, "start", second_fails)
    with pytest.raises(OSError, match="out of memory"):
        lanes.run([Job("sleeper", "test", ("sleep", str(pid_file))), Job("other", "test", ("exit", "0"))])
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)


def test_a_failed_job_stops_the_others_and_those_after_it_never_start(tmp_path):
    pid_file = tmp_path / "pid"
    jobs = [Job("sleeper", "test", ("sleep", str(pid_file))), Job("broken", "test", ("exit-after", str(pid_file), "3")),
            _stamp(tmp_path, "later", 0.0, after=("broken",))]  # fmt: skip
    lines: list[str] = []
    with pytest.raises(JobFailed, match=r"broken failed \(exit 3\)") as failed:
        _lanes(tmp_path, 2, lines).run(jobs)
    assert failed.value.log == tmp_path / "logs" / "broken.log"
    assert not (tmp_path / "later.t").exists()
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)  # the sleeper was ended


def test_with_drain_a_failure_lets_the_running_jobs_finish_and_starts_no_other(tmp_path):
    jobs = [
        _stamp(tmp_path, "long", 1.0),
        Job("broken", "test", ("exit", "3")),
        _stamp(tmp_path, "next", 0.0),
    ]
    lines: list[str] = []
    lanes = Lanes(Steps(CLI, preload=()), 2, tmp_path / "logs", echo=lines.append, drain=True)
    with pytest.raises(JobFailed, match=r"broken failed \(exit 3\)"):
        lanes.run(jobs)
    began, ended = _times(tmp_path, "long")
    assert ended - began >= 1.0  # ran to its end
    assert not (tmp_path / "next.t").exists()  # nothing started after the failure
    assert any("waiting for the 1 running job(s)" in line for line in lines)


def test_a_failed_demo_job_gives_one_line_with_its_command_and_log(tmp_path):
    d = demo.Demo(tmp_path / "out", demo.Plan())
    d.steps = Steps(CLI, preload=())
    d.lanes = _lanes(tmp_path, 2)
    with pytest.raises(SystemExit, match=r"step failed \(exit 4\): test exit 4; its output: .*logs/x\.log$"):
        d.side_by_side([Job("x", "test", ("exit", "4"))])


@pytest.mark.parametrize(
    ("jobs", "message"),
    [([Job("a", "test", ()), Job("a", "test", ())], "twice"),
     ([Job("a", "test", (), after=("b",)), Job("b", "test", ())], "not listed before"),
     ([Job("a", "test", (), after=("a",))], "not listed before")],
)  # fmt: skip
def test_duplicate_names_and_jobs_after_later_or_unknown_ones_are_refused(jobs, message):
    with pytest.raises(ValueError, match=message):
        check(jobs)


def _parent(
    tmp_path, cli: dict, jobs: list[tuple[str, tuple[str, ...]]], grace_s: float, session: bool = False
):
    """A process running `jobs` (name, args of `cli`'s test command) in two lanes with a grace of `grace_s`, SIGINT
    handled as in a command started from a shell (xdist's workers ignore it); in a session of its own if asked."""
    listed = ", ".join(f"Job({name!r}, 'test', {args!r})" for name, args in jobs)
    script = ("import signal, pathlib; signal.signal(signal.SIGINT, signal.default_int_handler); "
              "from evaluate.steps import Steps; from evaluate.schedule import Lanes, Job; "
              f"Lanes(Steps({cli!r}, preload=(), grace_s={grace_s}), 2, pathlib.Path({str(tmp_path / 'logs')!r}), "
              f"echo=lambda l: None).run([{listed}])")  # fmt: skip
    return subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True,
                            start_new_session=session)  # fmt: skip


def _end(parent: subprocess.Popen, pids: list) -> None:
    """Whatever a failed test left running: the parent and the steps whose pids were written."""
    parent.kill()
    for p in pids:
        with contextlib.suppress(ProcessLookupError, ValueError, FileNotFoundError):
            os.kill(int(p.read_text()), signal.SIGKILL)


def _sleepers(pids: list) -> list[tuple[str, tuple[str, ...]]]:
    """Jobs that write their pid and sleep, stopping for neither Ctrl-C nor its relay."""
    return [(p.name, ("sleep", str(p))) for p in pids]


def test_ctrl_c_stops_every_running_job(tmp_path):
    pids = [tmp_path / "p1", tmp_path / "p2"]
    parent = _parent(tmp_path, CLI, _sleepers(pids), grace_s=1)
    try:
        wait_for_pids(*pids)
        parent.send_signal(signal.SIGINT)
        assert parent.wait(timeout=30) != 0 and "KeyboardInterrupt" in parent.stderr.read()
        for p in pids:
            with pytest.raises(ProcessLookupError):
                os.kill(int(p.read_text()), 0)
    finally:
        _end(parent, pids)


@pytest.mark.parametrize(("cores", "lanes", "threads"), [(1, 1, 1), (2, 2, 1), (3, 2, 1), (16, 2, 8)])
def test_the_demo_fine_tunes_each_network_after_its_simulation_run_with_the_lanes_share_of_the_cores(
    tmp_path, monkeypatch, cores, lanes, threads
):
    monkeypatch.setattr(schedule, "cores", lambda: cores)
    d = demo.Demo(tmp_path, demo.Plan())
    assert (d.lanes.lanes, d.threads) == (lanes, threads)  # one core: one lane, not two sharing it
    jobs = demo.training_jobs(d, ["real.h5"])
    check(jobs)
    peer = demo.Plan().peer
    nets = ("detector", "ynet", "qnet", peer)
    assert sorted(j.name for j in jobs) == sorted([*nets, *(f"{n}-sim" for n in nets)])
    assert all(j.after == (f"{j.name}-sim",) for j in jobs if not j.name.endswith("-sim"))
    assert all(f"threads={threads}" in j.args for j in jobs)
    assert [j.name for j in demo.training_jobs(d, [])] == [
        "detector-sim",
        f"{peer}-sim",
        "ynet-sim",
        "qnet-sim",
    ]
    assert demo.Demo(tmp_path, demo.Plan(lanes=1)).threads == cores


@pytest.mark.parametrize("what", ["sleep", "pool"])  # the step itself; a worker pool's process under it
def test_sigterm_ends_the_demos_running_step_at_once_and_exits_143(tmp_path, what):
    pid = tmp_path / "pid"
    cli = {"test": "tests.evaluate.stepcommand"}  # a graspkit command line, as the demo's steps are
    script = ("import sys; from evaluate import demo; from evaluate.steps import Steps; "
              f"demo.Steps = lambda: Steps({cli!r}, preload=(), grace_s=600); "  # no step gets Ctrl-C's grace here
              f"demo.capture = lambda d: d.run('test', {what!r}, {str(pid)!r}); "
              f"sys.exit(demo.main(['-o', {str(tmp_path / 'demo')!r}]))")  # fmt: skip
    parent = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
    (child,) = wait_for_pids(pid)
    parent.send_signal(signal.SIGTERM)
    try:  # each sleeps 60 s: a demo that waited for it would not be back in 30
        assert parent.wait(timeout=30) == 143
        assert ends(child)  # ended, not left running
        assert "demo: terminated" in parent.stderr.read()  # only now: a live process would hold the pipe
    finally:
        parent.kill()


def test_each_job_that_ends_well_is_handed_to_finished_here_and_a_failed_one_is_not(tmp_path):
    handed: list[str] = []
    lanes = Lanes(Steps(CLI, preload=()), 1, tmp_path / "logs", echo=lambda line: None, drain=True,
                  finished=lambda job: handed.append(job.name))  # fmt: skip
    with pytest.raises(JobFailed, match="bad failed"):
        lanes.run([Job("good", "test", ("exit", "0")), Job("bad", "test", ("exit", "3")),
                   Job("after", "test", ("exit", "0"))])  # fmt: skip
    assert handed == ["good"]  # "bad" failed, and after it nothing started


@pytest.mark.parametrize("terminal", [True, False], ids=["terminal's Ctrl-C", "kill -INT to the parent"])
def test_ctrl_c_lets_every_running_graspkit_command_finish_its_cleanup_once(tmp_path, terminal):
    """Two lanes of graspkit commands whose cleanup takes 1.2 s each: both are passed the Ctrl-C at once, and a
    relay that comes after the terminal's does not cut either cleanup short."""
    pids, marks = [tmp_path / "p1", tmp_path / "p2"], [tmp_path / "m1", tmp_path / "m2"]
    jobs = [
        (f"j{k}", ("until-int", str(p), str(m))) for k, (p, m) in enumerate(zip(pids, marks, strict=True))
    ]
    parent = _parent(tmp_path, {"test": "tests.evaluate.stepcommand"}, jobs, grace_s=60, session=True)
    try:
        wait_for_pids(*pids)
        if terminal:
            os.killpg(parent.pid, signal.SIGINT)
        else:
            parent.send_signal(signal.SIGINT)
        assert parent.wait(timeout=30) != 0
        assert [m.read_text() for m in marks] == ["stopped\n", "stopped\n"]
    finally:
        _end(parent, pids)


def test_a_second_ctrl_c_during_the_grace_ends_every_step_at_once(tmp_path):
    """Steps that do not stop by themselves, a grace of 60 s: the second Ctrl-C ends them all now, not only the
    one being waited for."""
    pids = [tmp_path / "p1", tmp_path / "p2"]
    parent = _parent(tmp_path, CLI, _sleepers(pids), grace_s=60)
    try:
        wait_for_pids(*pids)
        parent.send_signal(signal.SIGINT)
        time.sleep(1.0)
        parent.send_signal(signal.SIGINT)
        assert parent.wait(timeout=25) != 0
        for p in pids:
            with pytest.raises(ProcessLookupError):
                os.kill(int(p.read_text()), 0)
    finally:
        _end(parent, pids)


def test_a_ctrl_c_while_a_step_starts_stops_that_step_too(tmp_path):
    """The Ctrl-C comes after the step started and before Lanes registered it: it is held until then."""
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as from a shell (xdist's workers ignore it)
    pid = tmp_path / "p"
    steps = Steps(CLI, preload=(), grace_s=1)
    start = steps.start

    def interrupted(module, args, log=None):
        step = start(module, args, log)
        wait_for_pids(pid)
        os.kill(os.getpid(), signal.SIGINT)
        return step

    steps.start = interrupted
    try:
        with pytest.raises(KeyboardInterrupt):
            Lanes(steps, 1, tmp_path / "logs", echo=lambda line: None).run(
                [Job("s", "test", ("sleep", str(pid)))]
            )
        assert ends(int(pid.read_text()))  # ended after the grace: it ignores Ctrl-C and its relay
    finally:
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(pid.read_text()), signal.SIGKILL)
