"""What the parts of one browser's view share: typed values waiting for a pause, quiet widget updates, and the
view as its panels see it (the Viewer protocol), so that no panel imports the view that holds it."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, Protocol

import viser

from annotate.model import Annotations, Command, Edit
from annotate.store import Store

TYPING_PAUSE = 0.6  # seconds without a keystroke before a typed value is applied


class Pending:
    """Typed values waiting for a pause in typing; the latest per key wins, applied in arrival order."""

    def __init__(self, submit: Callable[[Callable[[], None]], None]):
        self._submit = submit
        self._lock = threading.Lock()
        self._actions: dict[str, Callable[[], None]] = {}
        self._timer: threading.Timer | None = None

    def put(self, key: str, action: Callable[[], None]) -> None:
        with self._lock:
            self._actions.pop(key, None)
            self._actions[key] = action
            if self._timer is not None:
                self._timer.cancel()
            self._timer = threading.Timer(TYPING_PAUSE, self._submit, args=(self.flush,))
            self._timer.daemon = True
            self._timer.start()

    def has(self, key: str) -> bool:
        with self._lock:
            return key in self._actions

    def flush(self) -> None:
        """Apply everything pending now (on the edit queue)."""
        with self._lock:
            actions, self._actions = list(self._actions.values()), {}
            if self._timer is not None:
                self._timer.cancel()
        for action in actions:
            action()


def quietly_set(handle: Any, attr: str, value: Any) -> None:
    """Assign a widget property only when it differs (no needless messages to the browser)."""
    if getattr(handle, attr) != value:
        setattr(handle, attr, value)


class Viewer(Protocol):
    """What a panel uses of the view that holds it (annotate.view.ClientView)."""

    client: viser.ClientHandle
    model: Annotations
    store: Store
    index: int  # the sample shown
    selected: int | None  # uid of the selected rectangle
    centre: tuple[float, float] | None  # clicked centre of a rectangle to type
    pending: Pending

    def bind(self, register: Callable, action: Callable[[Any], None], flush: bool = True) -> None:
        """Queue `action(event)` on the edit queue for every event this browser causes."""

    def notify(self, title: str, body: str, color: str = "blue", close: float | None = 4.0) -> None: ...

    def edit(self, command: Command, i: int | None = None) -> Edit:
        """Apply a command to the shown sample (or sample i) as this browser."""

    def show(self, i: int) -> None:
        """Go to sample i."""

    def refresh(self) -> None:
        """Redraw the shown sample and everything the panels say about it."""

    def step(self, direction: int) -> None:
        """Next (+1) or previous (-1) sample under the filter."""

    def pick_proposal(self, pixel: tuple[float, float], smaller_than: float) -> bool:
        """Choose the model's proposal under the pointer if it is smaller (in area); False when none is."""
