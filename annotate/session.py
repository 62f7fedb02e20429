"""One annotation session: the file's store, its edit model, and saves (on request and by autosave)."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path

from annotate.model import Annotations
from annotate.store import SaveReport, Store
from graspdata.errors import GraspDataError

log = logging.getLogger("annotate")


class Session:
    """Saves run one at a time on a background saver thread; `save()` saves in the calling thread."""

    def __init__(self, path: str | Path, readonly: bool = False):
        self.store = Store(path, readonly)
        self.model = Annotations(self.store, readonly=self.store.readonly)
        self.saves = 0  # completed saves
        self.last: SaveReport | None = None
        self._save_lock = threading.Lock()
        self._done = threading.Condition()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._listeners: list[Callable[[SaveReport | None, str | None], None]] = []
        self._saver: threading.Thread | None = None

    @property
    def readonly(self) -> bool:
        return self.store.readonly

    def on_save(self, callback: Callable[[SaveReport | None, str | None], None]) -> None:
        """Call `callback(report, error)` after each save attempt (report None when nothing needed saving)."""
        self._listeners.append(callback)

    def save(self) -> SaveReport | None:
        """Write every unsaved change now; None when there is nothing to save. Raises GraspDataError."""
        with self._save_lock:
            if self.readonly or not self.model.dirty:
                return None
            snapshot = self.model.snapshot()
            report = self.store.save(snapshot)
            self.model.saved(snapshot)
            self.last = report
        log.info("saved %d samples in %.2f s", report.samples, report.seconds)
        return report

    def start(self, autosave: float | None = None) -> None:
        """Start the saver thread; with `autosave` seconds it also saves on that interval when needed."""
        self._saver = threading.Thread(target=self._run, args=(autosave,), name="annotate-saver", daemon=True)
        self._saver.start()

    def request_save(self) -> None:
        """Ask the saver thread to save what the model holds now (later edits may be included too)."""
        self._wake.set()

    def wait_saved(self, count: int, timeout: float) -> bool:
        """Block until at least `count` save attempts have finished."""
        with self._done:
            return self._done.wait_for(lambda: self.saves >= count, timeout)

    def _run(self, autosave: float | None) -> None:
        while not self._stop.is_set():
            self._wake.wait(autosave)
            self._wake.clear()
            if self._stop.is_set():
                break
            self._attempt()

    def _attempt(self) -> None:
        report, error = None, None
        try:
            report = self.save()
        except Exception as exc:  # the saver must outlive any failure: the page hears of it, the edits stay
            error = str(self._failure(exc))
        with self._done:
            self.saves += 1
            self._done.notify_all()
        for callback in self._listeners:
            callback(report, error)

    def _failure(self, exc: Exception) -> GraspDataError:
        """A failed save as a one-line error (an unexpected exception's traceback goes to the log)."""
        if isinstance(exc, GraspDataError):
            log.error("%s", exc)
            return exc
        log.exception("save failed")
        return GraspDataError(
            f"save failed ({type(exc).__name__}: {exc}; details in the server's log)", self.store.path
        )

    def close(self, save: bool = True) -> SaveReport | None:
        """Stop the saver thread, save what is left (unless told not to) and close the file."""
        self._stop.set()
        self._wake.set()
        if self._saver is not None:
            self._saver.join()
        try:
            return self.save() if save else None
        except GraspDataError:
            raise
        except Exception as exc:
            raise self._failure(exc) from exc
        finally:
            self.store.close()
