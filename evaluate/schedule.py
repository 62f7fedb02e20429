"""Independent demo steps side by side: on 2 cores two training runs of one thread each do more work per minute
than one of two threads (a detector step takes 0.86 s on one thread beside another run, 0.58 s on two alone;
GR-ConvNet 2.5 s against 1.9 s), so the demo trains its networks in lanes.

A job starts as soon as every job it comes after has finished and a lane is free, the first such job in list
order first. Each writes its output to its own log, after a line naming the command and when it started; a log
from an earlier start of the same job (an interrupted crossval going on) is kept above it. What a job computes
does not depend on which lane ran it or what ran beside it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from evaluate.steps import Step, Steps
from graspdata.interrupts import held

POLL_S = 0.2
TAIL_LINES = 15  # of a failed job's log, printed with the failure


@dataclass(frozen=True)
class Job:
    """One command: `module`'s command line with `args`, after the jobs named in `after`."""

    name: str  # unique; the log is <logs>/<name>.log
    module: str
    args: tuple[str, ...]
    after: tuple[str, ...] = ()


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def share(lanes: int) -> tuple[int, int]:
    """(lanes, torch threads in each) for `lanes` wanted on this machine's cores: one core gets one lane, not two
    sharing it; the threads a run uses change its figures in the last digits, so each lane's run is given them."""
    n = cores()
    lanes = min(lanes, n)
    return lanes, n // lanes


class JobFailed(Exception):
    """A job exited non-zero; the others were stopped."""

    def __init__(self, job: Job, code: int, log: Path):
        super().__init__(f"{job.name} failed (exit {code}); its output: {log}")
        self.job, self.code, self.log = job, code, log


def check(jobs: Sequence[Job]) -> None:
    """Names unique, and each job after earlier ones only (so the order has no cycle)."""
    seen: set[str] = set()
    for job in jobs:
        if job.name in seen:
            raise ValueError(f"job {job.name!r} twice")
        unknown = [a for a in job.after if a not in seen]
        if unknown:
            raise ValueError(f"job {job.name!r} comes after {unknown}, which are not listed before it")
        seen.add(job.name)


class Lanes:
    """Runs jobs at most `lanes` at once through `steps`; `echo` gets a line when each starts and ends, and
    `finished` each job that ended well (called here, while the others run on; no job starts meanwhile). After a
    job fails, the others are ended at once, or with `drain` go on to their end (none starts) before the failure
    is raised: a long training run beside the failed one keeps its work."""

    def __init__(
        self,
        steps: Steps,
        lanes: int,
        logs: Path,
        echo: Callable[[str], None] = print,
        drain: bool = False,
        finished: Callable[[Job], None] = lambda job: None,
    ):
        if lanes < 1:
            raise ValueError(f"lanes must be at least 1, not {lanes}")
        self.steps, self.lanes, self.logs, self.echo, self.drain = steps, lanes, logs, echo, drain
        self.finished = finished

    def run(self, jobs: Sequence[Job]) -> None:
        check(jobs)
        self.logs.mkdir(parents=True, exist_ok=True)
        waiting, done = list(jobs), set()
        running: dict[str, tuple[Job, Step, float, int]] = {}
        failed: JobFailed | None = None
        try:
            while (waiting and failed is None) or running:
                if failed is None:
                    self._start_ready(waiting, done, running)
                time.sleep(POLL_S)
                try:
                    self._reap(done, running)
                except JobFailed as failure:
                    if not self.drain:
                        raise
                    failed = failed or failure
                    self.echo(f"  waiting for the {len(running)} running job(s) to finish; none starts")
            if failed is not None:
                raise failed
        except KeyboardInterrupt:  # Ctrl-C, passed on to every job: let them stop
            self._stop(running, self.steps.grace_s)
            raise
        except BaseException:  # a job failed, or this process could not go on: end the others now
            self._stop(running, 0)
            raise

    @staticmethod
    def _stop(running: dict, grace_s: float) -> None:
        """Every running job stopped within one shared grace, each passed the Ctrl-C first. Interrupted again
        meanwhile (a second Ctrl-C, SIGTERM), the step being waited for is ended (Step.stop), the others at once,
        and that interruption is raised."""
        deadline = time.monotonic() + grace_s
        steps = [step for _, step, _, _ in running.values()]
        again: list[BaseException] = []

        def attempt(action: Callable[[], None]) -> None:
            try:
                action()
            except BaseException as error:  # raised below, once every step is ended
                again.append(error)

        for step in steps if grace_s > 0 else ():  # every step at once: each gets the whole grace
            attempt(step.interrupt)
        for step in steps:
            attempt(lambda s=step: s.stop(0.0 if again else max(0.0, deadline - time.monotonic())))
        if again:
            raise again[0]

    def _start_ready(self, waiting: list[Job], done: set[str], running: dict) -> None:
        for job in list(waiting):
            if len(running) >= self.lanes:
                return
            if all(a in done for a in job.after):
                waiting.remove(job)
                log, shown = self.log(job), f"$ {self.steps.shown(job.module)} {' '.join(job.args)}"
                earlier = log.is_file() and log.stat().st_size > 0
                stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
                with open(log, "a", encoding="utf-8") as f:
                    f.write(("\n" if earlier else "") + f"[{stamp}] {shown}\n")
                start = log.stat().st_size  # a failure shows what this start wrote, and nothing before
                self.echo(f"{shown}  > {log}")
                with held():  # a Ctrl-C meanwhile comes once the step is registered, so it is stopped too
                    step = self.steps.start(job.module, list(job.args), log)
                    running[job.name] = (job, step, time.perf_counter(), start)

    def _reap(self, done: set[str], running: dict) -> None:
        for name, (job, step, began, start) in list(running.items()):
            code = step.poll()
            if code is None:
                continue
            del running[name]
            if code != 0:
                self._fail(job, code, start)
            done.add(name)
            self.echo(f"  {name} finished in {time.perf_counter() - began:.0f} s")
            self.finished(job)

    def _fail(self, job: Job, code: int, start: int) -> None:
        """Echo the end of the failed start's output (none of an earlier start's) and raise JobFailed."""
        log = self.log(job)
        with open(log, "rb") as f:
            f.seek(start)
            text = f.read().decode(errors="replace")
        tail = text.replace("\r", "\n").splitlines()[-TAIL_LINES:]
        for line in tail:
            self.echo(f"  | {line}")
        raise JobFailed(job, code, log)

    def log(self, job: Job) -> Path:
        return self.logs / f"{job.name}.log"
