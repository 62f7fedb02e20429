"""The File folder: what is saved and when, Save, and the name the edit log records for this browser."""

from __future__ import annotations

from collections.abc import Callable

import viser

from annotate.model import EditError
from annotate.session import Session
from annotate.store import SaveReport
from annotate.widgets import Viewer, quietly_set


class FilePanel:
    def __init__(
        self,
        view: Viewer,
        gui: viser.GuiApi,
        session: Session,
        autosave: float | None,
        last_save_at: Callable[[], str],
    ):
        self.view, self.session, self.autosave, self.last_save_at = view, session, autosave, last_save_at
        key = view.client.client_id
        with gui.add_folder("File"):
            self.status = gui.add_markdown("")
            save = gui.add_button("Save", disabled=view.model.readonly)
            self.name = gui.add_text("Your name", f"client {key}", hint="recorded in the edit log")
        view.bind(save.on_click, lambda e: self.save())

    def author(self) -> str:
        return self.name.value.strip() or f"client {self.view.client.client_id}"

    def sync(self) -> None:
        quietly_set(self.status, "content", self._status())

    def _status(self) -> str:
        session, model = self.session, self.view.model
        if session.readonly:
            return f"**{session.store.notice}**"
        lines = [f"`{session.store.path.name}`"]
        lines.append(f"{model.unsaved} samples unsaved" if model.dirty else "all changes saved")
        if session.last is not None:
            lines.append(f"last save {self.last_save_at()} ({session.last.seconds:.2f} s)")
        lines.append(f"autosave every {self.autosave:g} s" if self.autosave else "autosave off")
        return "  \n".join(lines)

    def saved(self, report: SaveReport | None, error: str | None) -> None:
        """A save attempt finished (asked for by any browser, or by autosave)."""
        if error is not None:
            body = f"{error}. The edits are kept here; the next save writes them."
            self.view.notify("Save failed", body, "red", None)
        elif report is not None and report.samples + report.entries:
            self.view.notify("Saved", f"{report.samples} samples in {report.seconds:.2f} s", "green", 2.5)

    def save(self) -> None:
        if self.view.model.readonly:
            raise EditError("the file is open read-only")
        quietly_set(self.status, "content", "saving ...")
        self.session.request_save()
