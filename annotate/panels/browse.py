"""The Browse folder: previous and next sample under a filter, and jumps to an index or an id."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from annotate.model import FILTERS
from annotate.widgets import Viewer, quietly_set


class BrowsePanel:
    def __init__(self, view: Viewer, gui: viser.GuiApi, id_index: dict[str, int]):
        self.view, self.id_index = view, id_index
        with gui.add_folder("Browse"):
            go = gui.add_button_group("Go", ("Previous", "Next"))
            self.filter = gui.add_dropdown("Filter", tuple(FILTERS), initial_value="all samples")
            self.index = gui.add_number("Index", 0, min=0, max=max(len(view.model) - 1, 0), step=1)
            self.id = gui.add_text("Go to id", "", hint="a sample id, exactly")
        view.bind(go.on_click, lambda e: self.step(1 if e.target.value == "Next" else -1))
        view.bind(self.filter.on_update, self._filter_changed)
        view.bind(self.index.on_update, lambda e: view.pending.put("index", self._index_typed), False)
        view.bind(self.id.on_update, lambda e: view.pending.put("id", self._id_typed), False)

    def sync(self) -> None:
        quietly_set(self.index, "value", self.view.index)

    def step(self, direction: int) -> None:
        """Next (+1) or previous (-1) sample that the filter selects."""
        view = self.view
        matches = view.model.matching(self.filter.value)
        k = np.searchsorted(matches, view.index, side="right" if direction > 0 else "left")
        k = k if direction > 0 else k - 1
        if not 0 <= k < len(matches):
            where = "after" if direction > 0 else "before"
            view.notify("No more samples", f"no sample {where} this one matches '{self.filter.value}'")
            return
        view.show(int(matches[k]))

    def _filter_changed(self, _event: Any) -> None:
        view = self.view
        matches = view.model.matching(self.filter.value)
        if view.index in matches:
            return
        later = matches[matches > view.index]
        if len(later) or len(matches):
            view.show(int(later[0] if len(later) else matches[0]))
        else:
            view.notify("No samples", f"no sample matches '{self.filter.value}'")

    def _index_typed(self) -> None:
        i = int(self.index.value)
        if i != self.view.index and 0 <= i < len(self.view.model):
            self.view.show(i)

    def _id_typed(self) -> None:
        wanted = self.id.value.strip()
        if wanted in self.id_index:
            self.view.show(self.id_index[wanted])
        elif wanted:
            self.view.notify("Unknown id", f"no sample has the id {wanted!r}", "orange")
