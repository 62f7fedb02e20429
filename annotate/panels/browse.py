"""The Browse folder: previous and next sample under a filter, and jumps to an index or an id.

With --model, the filter "most uncertain first" walks the unreviewed samples by the model's uncertainty
(annotate.proposals), the most uncertain first; samples whose proposals are not computed yet come last."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from annotate.model import FILTERS
from annotate.widgets import Viewer, quietly_set

UNCERTAIN = "most uncertain first"


def by_uncertainty(unreviewed: np.ndarray, known: dict[int, float]) -> np.ndarray:
    """The unreviewed samples, computed ones by uncertainty (highest first, ties by index), then the rest."""
    done = sorted((i for i in unreviewed.tolist() if i in known), key=lambda i: (-known[i], i))
    rest = [i for i in unreviewed.tolist() if i not in known]
    return np.asarray(done + rest, np.int64)


class BrowsePanel:
    def __init__(
        self,
        view: Viewer,
        gui: viser.GuiApi,
        id_index: dict[str, int],
        uncertainties: Callable[[], dict[int, float]] | None = None,
    ):
        self.view, self.id_index, self.uncertainties = view, id_index, uncertainties
        names = (*FILTERS, UNCERTAIN) if uncertainties is not None else tuple(FILTERS)
        with gui.add_folder("Browse"):
            go = gui.add_button_group("Go", ("Previous", "Next"))
            self.filter = gui.add_dropdown("Filter", names, initial_value="all samples")
            self.index = gui.add_number("Index", 0, min=0, max=max(len(view.model) - 1, 0), step=1)
            self.id = gui.add_text("Go to id", "", hint="a sample id, exactly")
        view.bind(go.on_click, lambda e: self.step(1 if e.target.value == "Next" else -1))
        view.bind(self.filter.on_update, self._filter_changed)
        view.bind(self.index.on_update, lambda e: view.pending.put("index", self._index_typed), False)
        view.bind(self.id.on_update, lambda e: view.pending.put("id", self._id_typed), False)

    def sync(self) -> None:
        quietly_set(self.index, "value", self.view.index)

    def matches(self) -> np.ndarray:
        """The samples the filter selects, in the order Next walks them."""
        if self.filter.value == UNCERTAIN and self.uncertainties is not None:
            return by_uncertainty(self.view.model.matching("not yet reviewed"), self.uncertainties())
        return self.view.model.matching(self.filter.value)

    def _position(self, matches: np.ndarray, direction: int) -> int:
        """Where Next (+1) or Previous (-1) goes in `matches` from the shown sample."""
        if self.filter.value == UNCERTAIN:
            here = np.flatnonzero(matches == self.view.index)
            return int(here[0]) + direction if len(here) else (0 if direction > 0 else -1)
        k = np.searchsorted(matches, self.view.index, side="right" if direction > 0 else "left")
        return int(k if direction > 0 else k - 1)

    def step(self, direction: int) -> None:
        """Next (+1) or previous (-1) sample that the filter selects."""
        view = self.view
        matches = self.matches()
        k = self._position(matches, direction)
        if not 0 <= k < len(matches):
            where = "after" if direction > 0 else "before"
            view.notify("No more samples", f"no sample {where} this one matches '{self.filter.value}'")
            return
        view.show(int(matches[k]))

    def _filter_changed(self, _event: Any) -> None:
        view = self.view
        matches = self.matches()
        if self.filter.value == UNCERTAIN and len(matches):
            view.show(int(matches[0]))
            return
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
