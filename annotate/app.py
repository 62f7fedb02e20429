"""The annotator's Viser server: one view per browser, one edit queue for all of them.

Every browser sees the same model; an edit from any of them runs on the single edit-queue thread and is then
redrawn in every browser showing that sample. Saves run on the session's saver thread.
"""

from __future__ import annotations

import contextlib
import io
import logging
import queue
import threading
from collections.abc import Callable
from datetime import datetime

import numpy as np
import viser

from annotate.model import EditError
from annotate.proposer import ProposalService
from annotate.scene import ImageFrame
from annotate.session import Session
from annotate.store import SaveReport
from annotate.view import ClientView
from graspdata.errors import GraspDataError

log = logging.getLogger("annotate")


class EditQueue:
    """One worker thread running tasks in submission order."""

    def __init__(self) -> None:
        self._tasks: queue.SimpleQueue[Callable[[], None] | None] = queue.SimpleQueue()
        self._done = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="annotate-edits", daemon=True)
        self._thread.start()

    def submit(self, task: Callable[[], None]) -> None:
        self._tasks.put(task)

    def _run(self) -> None:
        while (task := self._tasks.get()) is not None:
            try:
                task()
            except Exception:
                log.exception("annotator task failed")
            with self._done:
                self._done.notify_all()

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Block until `predicate()` holds after some task (or now); False on timeout."""
        with self._done:
            return self._done.wait_for(predicate, timeout)

    def stop(self) -> None:
        self._tasks.put(None)
        self._thread.join()


def typical_jaw(session: Session) -> float:
    """The median jaw of the file's first rectangles (the default for new ones)."""
    h5 = session.store.file.h5
    jaws = h5["grasps/params"][:2000, 4]
    if len(jaws):
        return round(float(np.median(jaws)), 1)
    return round(max(session.store.size) / 25, 1)


class Annotator:
    """Serves a session to any number of browsers at http://host:port."""

    def __init__(
        self,
        session: Session,
        host: str = "127.0.0.1",
        port: int = 8080,
        autosave: float | None = 60.0,
        proposer: ProposalService | None = None,
    ):
        if len(session.model) == 0:
            raise GraspDataError("the file holds no samples; nothing to annotate", session.store.path)
        self.session = session
        self.proposer = proposer
        self.autosave = autosave
        self.frame = ImageFrame(session.store.size)
        self.default_jaw = typical_jaw(session)
        self.id_index = {sid: i for i, sid in enumerate(session.model.ids)}
        self.last_save_at = ""
        self.views: dict[int, ClientView] = {}
        self.queue = EditQueue()
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner; the CLI prints its own line
            self.server = viser.ViserServer(host=host, port=port, label="grasp-annotate", verbose=False)
        self.server.gui.configure_theme(show_share_button=False)
        self.server.gui.main_panel.dock_right()
        self.server.on_client_connect(lambda client: self.submit(lambda: self._connect(client)))
        self.server.on_client_disconnect(lambda client: self.submit(lambda: self._disconnect(client)))
        session.model.on_change(lambda i: self.submit(lambda: self._changed(i)))
        session.on_save(lambda report, error: self.submit(lambda: self._saved(report, error)))
        if proposer is not None:
            proposer.on_ready(lambda i: self.submit(lambda: self._proposed(i)))
        session.start(autosave)

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.port}"

    def submit(self, task: Callable[[], None]) -> None:
        self.queue.submit(task)

    def wait_for(self, predicate: Callable[[], bool], timeout: float = 30.0) -> bool:
        """Wait until `predicate()` holds after the edit queue ran something (for tests and scripts)."""
        return self.queue.wait_for(predicate, timeout)

    def _connect(self, client: viser.ClientHandle) -> None:
        self.views[client.client_id] = ClientView(self, client)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        view = self.views.pop(client.client_id, None)
        if view is not None:
            _apply_typed(view)  # what was typed just before the tab closed still counts

    def _changed(self, i: int) -> None:
        for view in list(self.views.values()):
            view.changed(i)

    def _proposed(self, i: int) -> None:
        """Sample i's proposals arrived: redraw the browsers showing it."""
        for view in list(self.views.values()):
            if view.index == i:
                view.refresh()

    def _saved(self, report: SaveReport | None, error: str | None) -> None:
        if report is not None:
            self.last_save_at = datetime.now().strftime("%H:%M:%S")
        for view in list(self.views.values()):
            view.saved(report, error)

    def _apply_all_typed(self) -> None:
        for view in list(self.views.values()):
            _apply_typed(view)

    def close(self, save: bool = True) -> SaveReport | None:
        """Stop serving, then save what is left (unless told not to) and close the file."""
        self.submit(self._apply_all_typed)  # a value typed just before Ctrl-C still counts
        self.queue.stop()  # finish the queued work while the browsers are still connected
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
        if self.proposer is not None:
            self.proposer.close()
        return self.session.close(save)


def _apply_typed(view: ClientView) -> None:
    """Apply the values a browser typed that still wait for the pause in typing (on the edit queue)."""
    with contextlib.suppress(EditError):
        view.pending.flush()
