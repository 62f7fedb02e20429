"""The Proposals folder (with --model): the model's ranked grasps on the shown sample, and accepting one as a
positive label, marking it negative, or opening it for editing. Proposals already made labels are hidden."""

from __future__ import annotations

import math

import viser

from annotate import scene
from annotate.model import EditError, FromProposal, Grasp, SampleState
from annotate.proposals import Proposal, uncertainty
from annotate.proposer import ProposalService
from annotate.widgets import Viewer, quietly_set
from graspdata.provenance import handled

BUTTONS = {"Accept": "accept", "Negative": "reject", "Edit": "edit"}


class ProposalPanel:
    def __init__(self, view: Viewer, gui: viser.GuiApi, service: ProposalService):
        self.view, self.service = view, service
        self.current: int | None = None  # rank of the proposal the keys and buttons act on
        with gui.add_folder("Proposals"):
            self.status = gui.add_markdown("")
            actions = gui.add_button_group("Proposal", tuple(BUTTONS))
            nxt = gui.add_button("Next proposal")
        view.bind(actions.on_click, lambda e: self.act(BUTTONS[e.target.value]))
        view.bind(nxt.on_click, lambda e: self.next())

    def open(self) -> list[Proposal]:
        """The shown sample's proposals that are not labels yet (net of undo), best first."""
        view = self.view
        found = self.service.get(view.index)
        if found is None:
            return []
        actions = [*view.store.actions(view.index), *view.model.unsaved_actions(view.index)]
        done = handled(actions, len(view.model.state(view.index).grasps))
        return [p for p in found.grasps if (found.model, p.rank) not in done]

    def sync(self, state: SampleState) -> list[Proposal]:
        """Update the folder; the open proposals (for the canvas) and the one acted on."""
        found = self.service.get(self.view.index)
        shown = self.open()
        if self.current not in {p.rank for p in shown}:
            self.current = shown[0].rank if shown else None
        quietly_set(self.status, "content", self._status(found, shown))
        return shown

    def _status(self, found, shown: list[Proposal]) -> str:
        model = f"model `{self.service.model[:12]}`"
        if found is None and (why := self.service.error(self.view.index)):
            return f"{model}: no proposals: {why}"
        if found is None:
            return f"{model}: computing ... ({self.service.pending()} samples to go)"
        if not found.grasps:
            return f"{model}: no grasp proposed (uncertainty {uncertainty(found):.2f})"
        head = f"{model}: {len(shown)} of {len(found.grasps)} open, uncertainty {uncertainty(found):.2f}"
        if self.current is None:
            return head
        p = next(p for p in shown if p.rank == self.current)
        return f"{head}  \n**#{p.rank}** score {p.score:.2f}: **G** accept, **B** negative, **O** edit, **H** next"

    def _chosen(self) -> Proposal:
        shown = {p.rank: p for p in self.open()}
        if self.current not in shown:
            raise EditError("no open proposal on this sample")
        return shown[self.current]

    def act(self, verb: str) -> None:
        """Make the chosen proposal a label (accept: positive; reject: negative; edit: positive, selected)."""
        p, view = self._chosen(), self.view
        instance = view.store.instance_at(view.index, p.params[0], p.params[1])  # as for a drawn rectangle
        view.edit(FromProposal.make(p.params, verb, p.rank, self.service.model, instance))
        if verb != "edit":
            view.selected = None
        self.current = None
        view.refresh()

    def next(self) -> None:
        shown = [p.rank for p in self.open()]
        if shown:
            k = shown.index(self.current) + 1 if self.current in shown else 0
            self.current = shown[k % len(shown)]
            self.view.refresh()

    def pick(self, pixel: tuple[float, float], smaller_than: float = math.inf) -> bool:
        """Choose the open proposal under the pointer if its area is below `smaller_than`; False if none is."""
        shown = self.open()
        k = scene.pick([Grasp(*p.params) for p in shown], *pixel)
        if k is None or shown[k].params[3] * shown[k].params[4] >= smaller_than:
            return False
        self.current = shown[k].rank
        return True
