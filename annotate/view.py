"""One browser's view of the annotator: the picture (annotate.canvas) and the side panel's folders
(annotate.panels), put together, with the hotkeys and what every part of the view shares.

Every callback only queues work: the annotator's single edit queue runs it, so this browser's events keep
their order and all browsers' edits are serialised. Number and text fields are applied once typing pauses.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import viser

from annotate.canvas import Canvas, Gestures
from annotate.model import Command, Edit, EditError
from annotate.panels.browse import BrowsePanel
from annotate.panels.file import FilePanel
from annotate.panels.history import HistoryPanel
from annotate.panels.proposals import ProposalPanel
from annotate.panels.rectangle import RectanglePanel
from annotate.panels.review import ReviewPanel
from annotate.proposer import ProposalService
from annotate.scene import ImageFrame
from annotate.session import Session
from annotate.store import SaveReport
from annotate.widgets import Pending, quietly_set


class Host(Protocol):
    """What a view uses of the server that shows it (annotate.app.Annotator); the view never imports the app."""

    session: Session
    frame: ImageFrame
    default_jaw: float
    id_index: dict[str, int]
    autosave: float | None
    last_save_at: str
    proposer: ProposalService | None  # with --model

    def submit(self, task: Callable[[], None]) -> None: ...


class ClientView:
    """The state and widgets of one connected browser."""

    def __init__(self, app: Host, client: viser.ClientHandle):
        self.app, self.client = app, client
        self.model, self.store = app.session.model, app.session.store
        self.index = 0
        self.selected: int | None = None  # uid of the selected rectangle
        self.centre: tuple[float, float] | None = None  # clicked centre for a typed rectangle
        self.pending = Pending(app.submit)
        gestures = Gestures(
            clicked=lambda pixel: self.rectangle.clicked(pixel),
            drawn=lambda grasp: self.rectangle.drawn(grasp),
            released=lambda uid, cx, cy, theta: self.rectangle.released(uid, cx, cy, theta),
            jaw=lambda: self.rectangle.jaw(),
        )
        self.canvas = Canvas(self, app.frame, gestures)
        gui = client.gui
        self.header = gui.add_markdown("")
        order = app.proposer.cache.uncertainties if app.proposer is not None else None
        self.browse = BrowsePanel(self, gui, app.id_index, order)
        self.proposals = ProposalPanel(self, gui, app.proposer) if app.proposer is not None else None
        self.canvas.add_view_folder(gui)
        self.rectangle = RectanglePanel(self, gui, app.frame.size, app.default_jaw)
        self.history = HistoryPanel(self, gui, self.author)
        self.review = ReviewPanel(self, gui)
        self.file = FilePanel(self, gui, app.session, app.autosave, lambda: app.last_save_at)
        self._add_hotkeys()
        self.canvas.top_view()
        self.show(0)
        if app.session.readonly:
            self.notify("Read-only", self.store.notice or "read-only", "orange", close=None)

    def _add_hotkeys(self) -> None:
        rectangle, review = self.rectangle, self.review
        hotkeys = (
            ("Next sample", "N", None, lambda: self.step(1)),
            ("Previous sample", "P", None, lambda: self.step(-1)),
            ("Mark reviewed, next", "R", None, review.reviewed_next),
            ("Flag or unflag", "F", None, review.toggle_flag),
            ("Toggle positive/negative", "T", None, rectangle.toggle_sign),
            ("Duplicate rectangle", "C", None, rectangle.duplicate),
            ("Delete rectangle", "delete", None, rectangle.delete),
            ("Deselect", "escape", None, rectangle.deselect),
            ("Copy all from previous sample", "V", None, rectangle.copy_previous),
            ("Undo", "Z", "cmd/ctrl", self.history.undo),
            ("Redo", "Y", "cmd/ctrl", self.history.redo),
            ("Redo (Shift)", "Z", "cmd/ctrl+shift", self.history.redo),
            ("Save", "enter", "cmd/ctrl", self.file.save),
        )
        if self.proposals is not None:
            proposals = self.proposals
            hotkeys += (
                ("Accept proposal", "G", None, lambda: proposals.act("accept")),
                ("Mark proposal negative", "B", None, lambda: proposals.act("reject")),
                ("Edit proposal", "O", None, lambda: proposals.act("edit")),
                ("Next proposal", "H", None, proposals.next),
            )
        for label, key, modifier, action in hotkeys:
            command = self.client.gui.add_command(label, hotkey=key, modifier=modifier)
            self.bind(command.on_trigger, lambda e, act=action: act())

    # ------------------------------------------------------------------------------------ plumbing

    @property
    def key(self) -> int:
        return self.client.client_id

    def author(self) -> str:
        return self.file.author()

    def bind(self, register: Callable, action: Callable[[Any], None], flush: bool = True) -> None:
        """Queue `action(event)` for every event this client causes (server-side value changes are ignored)."""

        async def callback(event: Any) -> None:
            if getattr(event, "client", None) is None:  # a value the server set
                return
            self.app.submit(lambda: self._run(action, event, flush))

        register(callback)

    def _run(self, action: Callable[[Any], None], event: Any, flush: bool) -> None:
        try:
            if flush:
                self.pending.flush()
            action(event)
        except EditError as exc:
            self.notify("Not done", str(exc), "red")
        except Exception as exc:
            self.notify("Internal error", f"{type(exc).__name__}: {exc} (details in the server's log)", "red")
            raise

    def notify(self, title: str, body: str, color: str = "blue", close: float | None = 4.0) -> None:
        self.client.add_notification(title, body, auto_close_seconds=close, color=color)

    def edit(self, command: Command, i: int | None = None) -> Edit:
        """Apply a command as this client; select the rectangle it adds, if any."""
        edit = self.model.apply(self.index if i is None else i, command, self.key, self.author())
        added = {g.uid for g in edit.after.grasps} - {g.uid for g in edit.before.grasps}
        if len(added) == 1:
            self.selected = added.pop()
            self.centre = None
        return edit

    # ------------------------------------------------------------------------------------- showing

    def show(self, i: int) -> None:
        """Go to sample i."""
        self.index = int(i)
        self.selected = self.centre = None
        if self.proposals is not None:
            self.proposals.current = None
            self.app.proposer.want(self.index)
        self.browse.sync()
        self.canvas.render()
        self.refresh()

    def step(self, direction: int) -> None:
        self.browse.step(direction)

    def pick_proposal(self, pixel: tuple[float, float], smaller_than: float) -> bool:
        """Choose the proposal under the pointer if smaller than `smaller_than` px^2 (False: none, or no --model)."""
        return self.proposals is not None and self.proposals.pick(pixel, smaller_than)

    def refresh(self) -> None:
        """Redraw the current sample and everything the panel says about it."""
        state = self.model.state(self.index)
        if self.selected is not None and all(g.uid != self.selected for g in state.grasps):
            self.selected = None
        self.canvas.draw(state)
        if self.proposals is not None:
            self.canvas.draw_proposals(self.proposals.sync(state), self.proposals.current)
        self.rectangle.sync(state)
        self.review.sync(state)
        self.sync_summary()

    def changed(self, i: int) -> None:
        """Sample i changed (from any client)."""
        if i == self.index:
            if self.canvas.quality.value:
                self.canvas.render()
            self.refresh()
        else:
            self.sync_summary()

    def sync_summary(self) -> None:
        state = self.model.state(self.index)
        negatives = sum(not g.positive for g in state.grasps)
        marks = (" · reviewed" if state.reviewed else "") + (" · **flagged**" if state.flagged else "")
        quietly_set(
            self.header, "content",
            f"**Sample {self.index + 1} of {len(self.model)}** `{self.model.ids[self.index]}`  \n"
            f"{len(state.grasps)} rectangles ({negatives} negative){marks}",
        )  # fmt: skip
        self.review.sync_progress()
        self.file.sync()

    def saved(self, report: SaveReport | None, error: str | None) -> None:
        self.sync_summary()
        self.file.saved(report, error)
