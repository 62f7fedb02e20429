"""The Rectangle folder: the selected rectangle's values and sign, adding, duplicating, deleting and copying
rectangles, and what the gestures on the picture (click, drag, gizmo) do to them."""

from __future__ import annotations

import math
from typing import Any

import viser

from annotate import scene
from annotate.metric import MetricView
from annotate.model import (
    PARAM_NAMES,
    CopyFrom,
    Create,
    Delete,
    Duplicate,
    EditError,
    Grasp,
    Move,
    Rotate,
    SampleState,
    Set,
    Toggle,
)
from annotate.widgets import Viewer, quietly_set

GEOMETRY = (("cx", "centre u (px)", 0.5), ("cy", "centre v (px)", 0.5), ("theta", "theta (deg)", 0.1),
            ("opening", "opening (px)", 0.5), ("jaw", "jaw (px)", 0.5))  # fmt: skip


class RectanglePanel:
    def __init__(self, view: Viewer, gui: viser.GuiApi, size: tuple[int, int], jaw: float):
        self.view = view
        self.new_positive = True  # the sign of new rectangles
        self.metric: tuple[int, MetricView] | None = None
        with gui.add_folder("Rectangle"):
            self.selection = gui.add_markdown("")
            self.fields = {name: self._field(gui, name, label, step) for name, label, step in GEOMETRY}
            h, w = size
            start = {"cx": (w - 1) / 2, "cy": (h - 1) / 2, "opening": round(3 * jaw, 1), "jaw": jaw}
            for name, value in start.items():
                self.fields[name].value = value
            self.positive = gui.add_checkbox("Positive", True, hint="positive (green) or negative (red)")
            actions = gui.add_button_group("Rectangle", ("Add", "Duplicate", "Delete"))
            self.default_jaw = gui.add_number("Jaw for new", jaw, min=0.5, step=0.5)
            copy = gui.add_button("Copy all from previous sample")
        view.bind(self.positive.on_update, self._sign_changed)
        view.bind(actions.on_click, self._action)
        view.bind(copy.on_click, lambda e: self.copy_previous())

    def _field(self, gui: viser.GuiApi, name: str, label: str, step: float) -> viser.GuiNumberHandle:
        field = gui.add_number(label, 0.0, step=step, min=0.0 if name in ("opening", "jaw") else None)
        self.view.bind(
            field.on_update, lambda e: self.view.pending.put(name, lambda: self._typed(name)), False
        )
        return field

    def jaw(self) -> float:
        """The jaw of a rectangle drawn now."""
        return float(self.default_jaw.value)

    # ---------------------------------------------------------------------------------------- showing

    def sync(self, state: SampleState) -> None:
        """Show the selected rectangle's values (or how to make one) without overwriting what is typed."""
        view = self.view
        if view.selected is None:
            quietly_set(self.selection, "content", "New rectangle: drag from one finger to the other, "
                        "or click its centre, type the values and press **Add**.")  # fmt: skip
            quietly_set(self.positive, "value", self.new_positive)
            if view.centre is not None:
                for name, value in zip(("cx", "cy"), view.centre, strict=True):
                    quietly_set(self.fields[name], "value", round(value, 1))
            return
        k = state.find(view.selected)
        grasp = state.grasps[k]
        sign = "positive" if grasp.positive else "negative"
        metric = self._metric().describe(grasp.params)
        quietly_set(
            self.selection,
            "content",
            f"Selected: **grasp {k}** ({sign}); drag the gizmo to move or rotate."
            + (f"  \nGripper: {metric}" if metric else ""),
        )
        for name, value in zip(PARAM_NAMES, grasp.params, strict=True):
            if not view.pending.has(name):
                shown = round(math.degrees(value) if name == "theta" else value, 1)
                quietly_set(self.fields[name], "value", shown)
        quietly_set(self.positive, "value", grasp.positive)

    def _metric(self) -> MetricView:
        """The metric view of the shown sample (read once per sample)."""
        index, store = self.view.index, self.view.store
        if self.metric is None or self.metric[0] != index:
            arrays = (store.image(index, name) for name in ("camera_K", "camera_pose", "depth_filled"))
            self.metric = (index, MetricView(*arrays))
        return self.metric[1]

    # --------------------------------------------------------------------------------------- gestures

    def clicked(self, pixel: tuple[float, float]) -> None:
        """Select the rectangle under the pointer, or mark the centre of one to type."""
        view = self.view
        state = view.model.state(view.index)
        k = scene.pick(state.grasps, *pixel)
        area = math.inf if k is None else state.grasps[k].opening * state.grasps[k].jaw
        if view.pick_proposal(pixel, area):  # the smallest rectangle under the pointer wins, proposals too
            view.selected = view.centre = None
        elif k is None:
            view.selected, view.centre = None, pixel
        else:
            view.selected, view.centre = state.grasps[k].uid, None
        view.refresh()

    def new_rectangle(self, cx: float, cy: float, theta: float, opening: float, jaw: float) -> Create:
        """A new rectangle of the sign for new ones, on the object under its centre."""
        view = self.view
        instance = view.store.instance_at(view.index, cx, cy)
        return Create(Grasp.make(cx, cy, theta, opening, jaw, self.new_positive, instance))

    def drawn(self, grasp: Grasp) -> None:
        self.view.edit(self.new_rectangle(*grasp.params))

    def released(self, uid: int, cx: float, cy: float, theta: float) -> None:
        """The gizmo let go at (cx, cy, theta): one edit that moves and/or turns the rectangle."""
        grasp = self.view.model.state(self.view.index).grasp(uid)
        moved = math.hypot(cx - grasp.cx, cy - grasp.cy) > 1e-3
        turned = abs(math.remainder(theta - grasp.theta, math.pi)) > 1e-4
        if moved and turned:
            self.view.edit(Set(uid, cx=cx, cy=cy, theta=theta))
        elif moved:
            self.view.edit(Move(uid, cx, cy))
        elif turned:
            self.view.edit(Rotate(uid, theta))

    # ---------------------------------------------------------------------------------------- editing

    def _typed(self, name: str) -> None:
        view = self.view
        value = float(self.fields[name].value)
        if name == "theta":
            value = math.radians(value)
        if view.selected is None:
            return
        grasp = view.model.state(view.index).grasp(view.selected)
        if not math.isclose(getattr(grasp, name), value, abs_tol=1e-3):
            view.edit(Set(view.selected, **{name: value}))
        if name == "jaw":
            self.default_jaw.value = round(value, 2)

    def _sign_changed(self, event: Any) -> None:
        view = self.view
        if view.selected is None:
            self.new_positive = bool(event.target.value)
        elif view.model.state(view.index).grasp(view.selected).positive != event.target.value:
            view.edit(Toggle(view.selected))

    def _action(self, event: Any) -> None:
        {"Add": self.add, "Duplicate": self.duplicate, "Delete": self.delete}[event.target.value]()

    def _selection(self) -> int:
        if self.view.selected is None:
            raise EditError("select a rectangle first (click it)")
        return self.view.selected

    def add(self) -> None:
        """A rectangle from the typed values (centre from the last click on an empty spot)."""
        v = {name: float(field.value) for name, field in self.fields.items()}
        self.view.edit(self.new_rectangle(v["cx"], v["cy"], math.radians(v["theta"]), v["opening"], v["jaw"]))

    def duplicate(self) -> None:
        self.view.edit(Duplicate(self._selection()))

    def delete(self) -> None:
        self.view.edit(Delete(self._selection()))
        self.view.selected = None

    def toggle_sign(self) -> None:
        self.view.edit(Toggle(self._selection()))

    def deselect(self) -> None:
        self.view.selected = self.view.centre = None
        self.view.refresh()

    def copy_previous(self) -> None:
        view = self.view
        if view.index == 0:
            raise EditError("the first sample has no previous sample")
        source = view.model.state(view.index - 1).grasps
        if not source:
            raise EditError(f"sample {view.index - 1} has no rectangles to copy")
        view.edit(CopyFrom(source, view.model.ids[view.index - 1]))
