"""Proposals computed in the background: a `grasp-eval propose` process, fed the wanted sample first, its
answers cached in memory and in a JSON-lines file beside the data file (keyed by what made them and by the
sample's id and content).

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
STDERR_LINES = 20  # the proposer's last stderr lines kept for an error message


def cache_path(data: Path) -> Path:
    """Where the proposals of a data file are cached: FILE.h5.proposals.jsonl beside it."""
    return data.with_name(data.name + ".proposals.jsonl")


class ProposalCache:
    """Proposals per sample index for one key: in memory, and appended to a JSON-lines file when given.

    An entry counts only when its key is this cache's (the same model, --top, options, producer and image
    size) and it was made on the sample's content now (`digest(i)`, checked once per sample): a stale one is
    never shown. `append=False` reads the file but never writes it (--readonly)."""

    def __init__(self, key: str, ids: list[str], path: Path | None = None,
                 digest: Callable[[int], str] | None = None, append: bool = True):  # fmt: skip
        self.key, self.path, self.append = key, path, append
        self._digest = digest
        self._index = {sid: i for i, sid in enumerate(ids)}
        self._lock = threading.Lock()
        self._by_sample: dict[int, Proposals] = {}
        self._unchecked: set[int] = set()
        if path is not None and path.is_file():
            self._read(path)

    def _read(self, path: Path) -> None:
        """Take the lines of this key for samples of this file; skip others and a torn last line."""
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                found = Proposals.from_record(json.loads(line))
            except ValueError:
                continue
            if found.key == self.key and found.sample_id in self._index:
                i = self._index[found.sample_id]
                self._by_sample[i] = found
                self._unchecked.add(i)

    def _valid(self, i: int) -> bool:
        """Whether sample i has proposals made on its content now (drops a stale one); under the lock."""
        if i in self._unchecked:
            self._unchecked.discard(i)
            if self._digest is not None and self._by_sample[i].content != self._digest(i):
                del self._by_sample[i]
        return i in self._by_sample

    def get(self, i: int) -> Proposals | None:
        with self._lock:
            return self._by_sample[i] if self._valid(i) else None

    def __contains__(self, i: int) -> bool:
        with self._lock:
            return self._valid(i)

    def put(self, i: int, found: Proposals) -> None:
        with self._lock:
            self._by_sample[i] = found
            self._unchecked.discard(i)
            if self.path is not None and self.append:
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
            return {i: uncertainty(self._by_sample[i]) for i in list(self._by_sample) if self._valid(i)}


class ProposalService:
    """Runs `grasp-eval propose` for one data file, one request in flight, the most wanted sample first.

    A sample the proposer answers with an error, or with a reply for another sample, gets `error(i)`; when the
    proposer ends, `stopped` says how (exit code, its last line on stderr), and nothing more is computed."""

    def __init__(self, model: Path, data: Path, ids: list[str], top: int = 5, cache: bool = True,
                 command: list[str] | None = None, digest: Callable[[int], str] | None = None,
                 readonly: bool = False):  # fmt: skip
        self.ids = ids
        argv = command or [sys.executable, "-m", "evaluate", "propose", "--model", str(model),
                           "--data", str(data), "--top", str(top)]  # fmt: skip
        self._process = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1
        )
        self._stderr_tail: collections.deque[str] = collections.deque(maxlen=STDERR_LINES)
        self._drain = threading.Thread(target=self._stderr, name="annotate-proposer-log", daemon=True)
        self._drain.start()
        try:
            first = self._header()
            self.model: str = first["model"]
            self.key: str = first["key"]
            path = cache_path(data) if cache else None
            self.cache = ProposalCache(self.key, ids, path, digest, append=not readonly)
            self._wanted = collections.deque(i for i in range(len(ids)) if i not in self.cache)
        except Exception as exc:
            self._stop()
            if isinstance(exc, GraspDataError):
                raise
            raise GraspDataError(f"--model: the proposer did not start ({type(exc).__name__}: {exc})",
                                 model) from None  # fmt: skip
        self.errors: dict[int, str] = {}
        self.stopped: str | None = None
        self._lock = threading.Condition()
        self._listeners: list[Callable[[int], None]] = []
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="annotate-proposer", daemon=True)
        self._thread.start()

    def _header(self) -> dict:
        """The process's first line, or a one-line error with the last line it wrote on stderr."""
        line = _read_line(self._process, START_TIMEOUT)
        try:
            first = json.loads(line) if line else {}
        except ValueError:
            first = {}
        if not isinstance(first, dict) or "model" not in first or "key" not in first:
            self._stop()
            raise GraspDataError(f"--model: the proposer did not start ({self._last_words()})")
        return first

    def _last_words(self) -> str:
        """The proposer's last line on stderr (after it ended), or 'no output'."""
        self._drain.join(2.0)
        return self._stderr_tail[-1] if self._stderr_tail else "no output"

    def on_ready(self, callback: Callable[[int], None]) -> None:
        """Call `callback(sample_index)` (from the proposer's thread) when a sample's proposals arrive, its
        error does, or (for every sample still wanted) the proposer stops."""
        self._listeners.append(callback)

    def get(self, i: int) -> Proposals | None:
        """Sample i's proposals, None until computed (never waits)."""
        return self.cache.get(i)

    def error(self, i: int) -> str | None:
        """Why sample i has no proposals (the proposer's error, or its stop), None when none is known."""
        return self.errors.get(i) or self.stopped

    def want(self, i: int) -> None:
        """Compute sample i next (the sample a browser shows)."""
        with self._lock:
            if i in self.cache or i in self.errors:
                return
            if i in self._wanted:
                self._wanted.remove(i)
            self._wanted.appendleft(i)
            self._lock.notify_all()

    def pending(self) -> int:
        with self._lock:
            return 0 if self.stopped else len(self._wanted)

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
                self._died(i)
                return
            self._received(i, line)

    def _died(self, i: int) -> None:
        """The proposer ended: say so, once, to every sample still waiting."""
        code = self._process.poll()
        if code is None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                code = self._process.wait(2.0)
        if self._closed:
            return
        self.stopped = f"proposer stopped: exit {code}, {self._last_words()}"
        log.error("%s; no more proposals", self.stopped)
        with self._lock:
            waiting = [i, *self._wanted]
        for k in waiting:
            self._tell(k)

    def _received(self, i: int, line: str) -> None:
        try:
            record = json.loads(line)
            if not isinstance(record, dict):
                raise ValueError("not a JSON object")
            if record.get("sample") != i or record.get("id", self.ids[i]) != self.ids[i]:
                raise ValueError(f"a reply for sample {record.get('sample')} {record.get('id')!r}, dropped")
            if "error" in record:
                raise ValueError(record["error"])
            found = Proposals.from_record(record)
        except ValueError as exc:
            log.error("no proposals for sample %d: %s", i, exc)
            self.errors[i] = str(exc)
        else:
            self.cache.put(i, found)
        self._tell(i)

    def _tell(self, i: int) -> None:
        for callback in self._listeners:
            callback(i)

    def _stderr(self) -> None:
        for line in self._process.stderr:
            if line.strip():
                self._stderr_tail.append(line.strip())
                log.info("proposer: %s", line.rstrip())

    def _stop(self) -> None:
        """Kill the process and reap it."""
        with contextlib.suppress(OSError):
            self._process.kill()
        self._process.wait()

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
            self._stop()


def _read_line(process: subprocess.Popen, timeout: float) -> str:
    """One line of the process's stdout, or '' when it ends or `timeout` s pass first."""
    result: list[str] = []
    reader = threading.Thread(target=lambda: result.append(process.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    return result[0] if result else ""
