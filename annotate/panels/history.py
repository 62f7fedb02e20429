"""The Edit folder: undo and redo of this browser's own edits."""

from __future__ import annotations

from collections.abc import Callable

import viser

from annotate.widgets import Viewer


class HistoryPanel:
    def __init__(self, view: Viewer, gui: viser.GuiApi, author: Callable[[], str]):
        self.view, self.author = view, author
        with gui.add_folder("Edit"):
            history = gui.add_button_group("History", ("Undo", "Redo"))
        view.bind(history.on_click, lambda e: self.undo() if e.target.value == "Undo" else self.redo())

    def undo(self) -> None:
        self._step(self.view.model.undo, "Undo", "undo")

    def redo(self) -> None:
        self._step(self.view.model.redo, "Redo", "redo")

    def _step(self, step: Callable, title: str, verb: str) -> None:
        edit = step(self.view.client.client_id, self.author())
        if edit is None:
            self.view.notify(title, f"nothing to {verb}")
            return
        if edit.sample != self.view.index:
            self.view.show(edit.sample)
        self.view.notify(title, f"{edit.what} (sample {edit.sample})", close=2.5)
