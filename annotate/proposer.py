"""Proposals computed in the background: a `grasp-eval propose` process, fed the wanted sample first, its
answers cached in memory and in a JSON-lines file beside the data file (keyed by model id and sample id).

The annotator never imports the evaluation code: the model runs in its own process (docs/annotate.md).
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from annotate.proposals import Proposals, uncertainty
from graspdata.errors import GraspDataError

log = logging.getLogger("annotate")
START_TIMEOUT = 300.0  # s for the model to load and answer with its header


def cache_path(data: Path) -> Path:
    """Where the proposals of a data file are cached: FILE.h5.proposals.jsonl beside it."""
    return data.with_name(data.name + ".proposals.jsonl")


class ProposalCache:
    """Proposals per sample index for one model: in memory, and appended to a JSON-lines file when given."""

    def __init__(self, model: str, ids: list[str], path: Path | None = None):
        self.model, self.path = model, path
        self._index = {sid: i for i, sid in enumerate(ids)}
        self._lock = threading.Lock()
        self._by_sample: dict[int, Proposals] = {}
        if path is not None and path.is_file():
            self._read(path)

    def _read(self, path: Path) -> None:
        """Take the lines of this model for samples of this file; skip others and a torn last line."""
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                found = Proposals.from_record(json.loads(line))
            except ValueError:
                continue
            if found.model == self.model and found.sample_id in self._index:
                self._by_sample[self._index[found.sample_id]] = found

    def get(self, i: int) -> Proposals | None:
        with self._lock:
            return self._by_sample.get(i)

    def __contains__(self, i: int) -> bool:
        with self._lock:
            return i in self._by_sample

    def put(self, i: int, found: Proposals) -> None:
        with self._lock:
            self._by_sample[i] = found
            if self.path is not None:
                try:
                    with self.path.open("a", encoding="utf-8") as f:
                        f.write(json.dumps(found.record(i)) + "\n")
                except OSError as exc:
                    log.warning(
                        "proposal cache %s not written (%s); keeping proposals in memory", self.path, exc
                    )
                    self.path = None

    def uncertainties(self) -> dict[int, float]:
        """Uncertainty of every sample computed so far."""
        with self._lock:
            return {i: uncertainty(p) for i, p in self._by_sample.items()}


class ProposalService:
    """Runs `grasp-eval propose` for one data file, one request in flight, the most wanted sample first."""

    def __init__(self, model: Path, data: Path, ids: list[str], top: int = 5, cache: bool = True,
                 command: list[str] | None = None):  # fmt: skip
        self.ids = ids
        argv = command or [sys.executable, "-m", "evaluate", "propose", "--model", str(model),
                           "--data", str(data), "--top", str(top)]  # fmt: skip
        self._process = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1
        )
        first = self._header(model)
        self.model: str = first["model"]
        self.cache = ProposalCache(self.model, ids, cache_path(data) if cache else None)
        self._wanted = collections.deque(i for i in range(len(ids)) if i not in self.cache)
        self._lock = threading.Condition()
        self._listeners: list[Callable[[int], None]] = []
        self._closed = False
        threading.Thread(target=self._stderr, name="annotate-proposer-log", daemon=True).start()
        self._thread = threading.Thread(target=self._run, name="annotate-proposer", daemon=True)
        self._thread.start()

    def _header(self, model: Path) -> dict:
        """The process's first line, or a one-line error with the last line it wrote on stderr."""
        line = _read_line(self._process, START_TIMEOUT)
        try:
            first = json.loads(line) if line else {}
        except ValueError:
            first = {}
        if "model" not in first:
            self._process.kill()
            reason = (self._process.stderr.read() or "").strip().splitlines() if self._process.stderr else []
            raise GraspDataError(f"--model: the proposer did not start ({reason[-1] if reason else 'no output'})",
                                 model)  # fmt: skip
        return first

    def on_ready(self, callback: Callable[[int], None]) -> None:
        """Call `callback(sample_index)` (from the proposer's thread) when a sample's proposals arrive."""
        self._listeners.append(callback)

    def get(self, i: int) -> Proposals | None:
        """Sample i's proposals, None until computed (never waits)."""
        return self.cache.get(i)

    def want(self, i: int) -> None:
        """Compute sample i next (the sample a browser shows)."""
        with self._lock:
            if i in self.cache:
                return
            if i in self._wanted:
                self._wanted.remove(i)
            self._wanted.appendleft(i)
            self._lock.notify_all()

    def pending(self) -> int:
        with self._lock:
            return len(self._wanted)

    def _next(self) -> int | None:
        with self._lock:
            while not self._closed:
                while self._wanted:
                    i = self._wanted.popleft()
                    if i not in self.cache:
                        return i
                self._lock.wait()
            return None

    def _run(self) -> None:
        process = self._process
        while (i := self._next()) is not None:
            try:
                process.stdin.write(f"{i}\n")
                process.stdin.flush()
                line = process.stdout.readline()
            except (OSError, ValueError):
                line = ""
            if not line:
                log.error("the proposer stopped (exit code %s); no more proposals", process.poll())
                return
            self._received(i, line)

    def _received(self, i: int, line: str) -> None:
        try:
            record = json.loads(line)
            if "error" in record:
                raise ValueError(record["error"])
            found = Proposals.from_record(record)
        except ValueError as exc:
            log.error("no proposals for sample %d: %s", i, exc)
            return
        self.cache.put(i, found)
        for callback in self._listeners:
            callback(i)

    def _stderr(self) -> None:
        for line in self._process.stderr:
            if line.strip():
                log.info("proposer: %s", line.rstrip())

    def close(self) -> None:
        """Stop the proposer process (what it computed stays in the cache file)."""
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        if self._process.stdin:
            with contextlib.suppress(OSError):
                self._process.stdin.close()
        try:
            self._process.wait(5)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()


def _read_line(process: subprocess.Popen, timeout: float) -> str:
    """One line of the process's stdout, or '' when it ends or `timeout` s pass first."""
    result: list[str] = []
    reader = threading.Thread(target=lambda: result.append(process.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    return result[0] if result else ""
