"""The Review folder: the shown sample's reviewed and flagged marks and note, and the file's progress."""

from __future__ import annotations

import viser

from annotate.model import Review, SampleState
from annotate.widgets import Viewer, quietly_set


class ReviewPanel:
    def __init__(self, view: Viewer, gui: viser.GuiApi):
        self.view = view
        with gui.add_folder("Review"):
            self.reviewed = gui.add_checkbox("Reviewed", False)
            self.flagged = gui.add_checkbox("Flagged", False)
            self.note = gui.add_text("Note", "")
            review_next = gui.add_button("Mark reviewed, next")
            self.progress_bar = gui.add_progress_bar(0.0)
            self.progress_text = gui.add_markdown("")
        view.bind(self.reviewed.on_update, lambda e: view.edit(Review(reviewed=e.target.value)))
        view.bind(self.flagged.on_update, lambda e: view.edit(Review(flagged=e.target.value)))
        view.bind(self.note.on_update, lambda e: view.pending.put("note", self._note_typed), False)
        view.bind(review_next.on_click, lambda e: self.reviewed_next())

    def sync(self, state: SampleState) -> None:
        quietly_set(self.reviewed, "value", state.reviewed)
        quietly_set(self.flagged, "value", state.flagged)
        if not self.view.pending.has("note"):
            quietly_set(self.note, "value", state.note)

    def sync_progress(self) -> None:
        done, total = self.view.model.progress()
        quietly_set(self.progress_bar, "value", 100.0 * done / max(total, 1))
        quietly_set(self.progress_text, "content", f"Reviewed {done} / {total}")

    def _note_typed(self) -> None:
        if self.note.value != self.view.model.state(self.view.index).note:
            self.view.edit(Review(note=self.note.value))

    def toggle_flag(self) -> None:
        self.view.edit(Review(flagged=not self.view.model.state(self.view.index).flagged))

    def reviewed_next(self) -> None:
        if not self.view.model.state(self.view.index).reviewed:
            self.view.edit(Review(reviewed=True))
        self.view.step(1)
