"""One browser's view of the annotator: its panel, its scene, and what its gestures and keys do.

Every callback only queues work: the annotator's single edit queue runs it, so this client's events keep their
order and all clients' edits are serialised. Number and text fields are applied once typing pauses.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import viser

from annotate import scene
from annotate.metric import MetricView
from annotate.model import (
    FILTERS,
    PARAM_NAMES,
    CopyFrom,
    Create,
    Delete,
    Duplicate,
    Edit,
    EditError,
    Grasp,
    Move,
    Review,
    Rotate,
    SampleState,
    Set,
    Toggle,
    params_of,
)
from annotate.scene import ImageFrame
from annotate.session import Session
from annotate.store import SaveReport
from graspdata.labels import label_maps

TYPING_PAUSE = 0.6  # seconds without a keystroke before a typed value is applied
THICKNESS = {"edges": 3.0, "fingers": 6.0, "axis": 2.0}
FOV = math.radians(25)
GEOMETRY = (("cx", "centre u (px)", 0.5), ("cy", "centre v (px)", 0.5), ("theta", "theta (deg)", 0.1),
            ("opening", "opening (px)", 0.5), ("jaw", "jaw (px)", 0.5))  # fmt: skip
HOTKEYS = (
    ("Next sample", "N", None, "step_next"),
    ("Previous sample", "P", None, "step_previous"),
    ("Mark reviewed, next", "R", None, "reviewed_next"),
    ("Flag or unflag", "F", None, "toggle_flag"),
    ("Toggle positive/negative", "T", None, "toggle_sign"),
    ("Duplicate rectangle", "C", None, "duplicate"),
    ("Delete rectangle", "delete", None, "delete"),
    ("Deselect", "escape", None, "deselect"),
    ("Copy all from previous sample", "V", None, "copy_previous"),
    ("Undo", "Z", "cmd/ctrl", "undo"),
    ("Redo", "Y", "cmd/ctrl", "redo"),
    ("Redo (Shift)", "Z", "cmd/ctrl+shift", "redo"),
    ("Save", "enter", "cmd/ctrl", "save"),
)


class Host(Protocol):
    """What a view uses of the server that shows it (annotate.app.Annotator); the view never imports the app."""

    session: Session
    frame: ImageFrame
    default_jaw: float
    id_index: dict[str, int]
    autosave: float | None
    last_save_at: str

    def submit(self, task: Callable[[], None]) -> None: ...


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


class ClientView:
    """The state and widgets of one connected browser."""

    def __init__(self, app: Host, client: viser.ClientHandle):
        self.app = app
        self.client = client
        self.model = app.session.model
        self.store = app.session.store
        self.frame = app.frame
        self.index = 0
        self.metric: tuple[int, MetricView] | None = None
        self.selected: int | None = None  # uid of the selected rectangle
        self.centre: tuple[float, float] | None = None  # clicked centre for a typed rectangle
        self.finger: tuple[float, float] | None = None  # where the current drag started
        self.gizmo: viser.TransformControlsHandle | None = None
        self.gizmo_uid: int | None = None
        self.pending = Pending(app.submit)
        self.new_positive = True  # the sign of new rectangles
        self._build_scene()
        self._build_panel()
        self._build_hotkeys()
        self.fitted = (0.0, 0.0)  # (aspect, camera z) of the last top view
        self.top_view()
        self._bind(self.client.camera.on_update, self._camera_moved, flush=False)
        self.show(0)
        if app.session.readonly:
            self.notify("Read-only", self.store.notice or "read-only", "orange", close=None)

    # ------------------------------------------------------------------------------------ plumbing

    @property
    def key(self) -> int:
        return self.client.client_id

    @property
    def author(self) -> str:
        return self.name.value.strip() or f"client {self.key}"

    def _bind(self, register: Callable, action: Callable[[Any], None], flush: bool = True) -> None:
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

    @staticmethod
    def _set(handle: Any, attr: str, value: Any) -> None:
        """Assign a widget property only when it differs (no needless messages)."""
        if getattr(handle, attr) != value:
            setattr(handle, attr, value)

    # --------------------------------------------------------------------------------------- scene

    def _build_scene(self) -> None:
        w, h = self.frame.extent
        blank = np.zeros((*self.frame.size, 3), np.uint8)
        self.image = self.client.scene.add_image(
            "/image", blank, w, h, format="jpeg", jpeg_quality=92, cast_shadow=False, receive_shadow=False
        )
        self._bind(self.image.on_click, self._clicked)
        self._bind(self.image.on_drag, self._dragged)

    def top_view(self, _event: Any = None) -> None:
        """Look straight down on the whole image."""
        camera = self.client.camera
        aspect = camera.aspect if camera.aspect and camera.aspect > 0 else 1.5
        w, h = self.frame.extent
        distance = 1.08 * max(h, w / aspect) / (2 * math.tan(FOV / 2))
        with self.client.atomic():
            camera.fov = FOV
            camera.up_direction = (0.0, -1.0, 0.0)
            camera.position = (0.0, 0.0, -distance)  # moves look_at along with it
            camera.look_at = (0.0, 0.0, 0.0)
        self.fitted = (aspect, -distance)

    def _camera_moved(self, camera: viser.CameraHandle) -> None:
        """Fit the view again when the canvas changes shape while the camera is still at the top view."""
        aspect, z = self.fitted
        untouched = np.allclose(camera.position, (0.0, 0.0, z), atol=1e-6)
        if untouched and camera.aspect > 0 and abs(camera.aspect - aspect) > 1e-3:
            self.top_view()

    def _render_image(self) -> None:
        rgb = self.store.image(self.index, "rgb")
        depth = self.store.image(self.index, "depth") if self.depth.value else None
        quality = None
        if self.quality.value:
            grasps = self.model.state(self.index).grasps
            params = params_of(grasps)
            positive = np.asarray([g.positive for g in grasps], bool)
            quality = label_maps(params, positive, self.frame.size, self.store.quality_mode)[0]
        self.image.image = scene.picture(rgb, depth, quality)

    def _lines(self, prefix: str, layers: dict, **pose: Any) -> None:
        for name, (points, colours) in layers.items():
            path = f"{prefix}_{name}"
            if len(points) == 0:
                self.client.scene.remove_by_name(path)
                continue
            self.client.scene.add_line_segments(
                path, points, colours, thickness=THICKNESS[name], thickness_units="screen",
                scale=1 / self.frame.scale, **pose,
            )  # fmt: skip

    def _draw(self, state: SampleState) -> None:
        others = [g for g in state.grasps if g.uid != self.selected]
        self._lines("/grasps", scene.outline(others), position=self.frame.origin)
        self._draw_gizmo(state)
        if self.centre is not None and self.selected is None:
            marker = scene.cross(*self.centre, size=max(3.0, self.frame.scale / 60))
            colours = np.full((*marker.shape[:2], 3), scene.SELECTED, np.uint8)
            self._lines("/centre", {"axis": (marker, colours)}, position=self.frame.origin)
        else:
            self.client.scene.remove_by_name("/centre_axis")

    def _draw_gizmo(self, state: SampleState) -> None:
        if self.selected is None:
            if self.gizmo is not None:
                self.gizmo.remove()
                self.gizmo = self.gizmo_uid = None
            return
        grasp = state.grasp(self.selected)
        position, wxyz = self.frame.pose(grasp)
        if self.gizmo is None or self.gizmo_uid != self.selected:
            if self.gizmo is not None:
                self.gizmo.remove()
            self.gizmo = self.client.scene.add_transform_controls(
                "/gizmo",
                scale=0.12,
                active_axes=(True, True, False),
                depth_test=False,
                position=position,
                wxyz=wxyz,
            )
            self.gizmo_uid = self.selected
            self._bind(self.gizmo.on_update, self._gizmo_moved)
        else:
            self.gizmo.position, self.gizmo.wxyz = position, wxyz
        self._lines("/gizmo/rect", scene.local_outline(grasp))

    # --------------------------------------------------------------------------------------- panel

    def _build_panel(self) -> None:
        gui = self.client.gui
        self.header = gui.add_markdown("")
        with gui.add_folder("Browse"):
            self._build_browse(gui)
        with gui.add_folder("View"):
            self.depth = gui.add_checkbox("Depth", False, hint="show depth instead of RGB")
            self.quality = gui.add_checkbox("Quality label", False, hint="overlay the quality label")
            self.reset = gui.add_button("Top view")
        with gui.add_folder("Rectangle"):
            self._build_rectangle(gui)
        with gui.add_folder("Edit"):
            self.history = gui.add_button_group("History", ("Undo", "Redo"))
        with gui.add_folder("Review"):
            self._build_review(gui)
        with gui.add_folder("File"):
            self.status = gui.add_markdown("")
            self.save_button = gui.add_button("Save", disabled=self.model.readonly)
            self.name = gui.add_text("Your name", f"client {self.key}", hint="recorded in the edit log")
        self._bind(self.depth.on_update, lambda e: self._render_image())
        self._bind(self.quality.on_update, lambda e: self._render_image())
        self._bind(self.reset.on_click, self.top_view)
        self._bind(self.history.on_click, lambda e: self.undo() if e.target.value == "Undo" else self.redo())
        self._bind(self.save_button.on_click, lambda e: self.save())

    def _build_browse(self, gui: viser.GuiApi) -> None:
        self.go = gui.add_button_group("Go", ("Previous", "Next"))
        self.filter = gui.add_dropdown("Filter", tuple(FILTERS), initial_value="all samples")
        self.index_field = gui.add_number("Index", 0, min=0, max=max(len(self.model) - 1, 0), step=1)
        self.id_field = gui.add_text("Go to id", "", hint="a sample id, exactly")
        self._bind(self.go.on_click, lambda e: self.step(1 if e.target.value == "Next" else -1))
        self._bind(self.filter.on_update, self._filter_changed)
        self._bind(self.index_field.on_update, lambda e: self.pending.put("index", self._index_typed), False)
        self._bind(self.id_field.on_update, lambda e: self.pending.put("id", self._id_typed), False)

    def _build_rectangle(self, gui: viser.GuiApi) -> None:
        self.selection = gui.add_markdown("")
        self.fields = {}
        for name, label, step in GEOMETRY:
            field = gui.add_number(label, 0.0, step=step, min=0.0 if name in ("opening", "jaw") else None)
            self.fields[name] = field
            self._bind(field.on_update, lambda e, n=name: self.pending.put(n, lambda: self._typed(n)), False)
        h, w = self.frame.size
        start = {"cx": (w - 1) / 2, "cy": (h - 1) / 2, "opening": round(3 * self.app.default_jaw, 1)}
        for name, value in {**start, "jaw": self.app.default_jaw}.items():
            self.fields[name].value = value
        self.positive = gui.add_checkbox("Positive", True, hint="positive (green) or negative (red)")
        self.actions = gui.add_button_group("Rectangle", ("Add", "Duplicate", "Delete"))
        self.default_jaw = gui.add_number("Jaw for new", self.app.default_jaw, min=0.5, step=0.5)
        self.copy_button = gui.add_button("Copy all from previous sample")
        self._bind(self.positive.on_update, self._sign_changed)
        self._bind(self.actions.on_click, self._action)
        self._bind(self.copy_button.on_click, lambda e: self.copy_previous())

    def _build_review(self, gui: viser.GuiApi) -> None:
        self.reviewed = gui.add_checkbox("Reviewed", False)
        self.flagged = gui.add_checkbox("Flagged", False)
        self.note = gui.add_text("Note", "")
        self.review_next = gui.add_button("Mark reviewed, next")
        self.progress_bar = gui.add_progress_bar(0.0)
        self.progress_text = gui.add_markdown("")
        self._bind(self.reviewed.on_update, lambda e: self._edit(Review(reviewed=e.target.value)))
        self._bind(self.flagged.on_update, lambda e: self._edit(Review(flagged=e.target.value)))
        self._bind(self.note.on_update, lambda e: self.pending.put("note", self._note_typed), False)
        self._bind(self.review_next.on_click, lambda e: self.reviewed_next())

    def _build_hotkeys(self) -> None:
        for label, key, modifier, method in HOTKEYS:
            command = self.client.gui.add_command(label, hotkey=key, modifier=modifier)
            self._bind(command.on_trigger, lambda e, m=method: getattr(self, m)())

    # ------------------------------------------------------------------------------------- showing

    def show(self, i: int) -> None:
        """Go to sample i."""
        self.index = int(i)
        self.selected = self.centre = None
        self._set(self.index_field, "value", self.index)
        self._render_image()
        self.refresh()

    def refresh(self) -> None:
        """Redraw the current sample and everything the panel says about it."""
        state = self.model.state(self.index)
        if self.selected is not None and all(g.uid != self.selected for g in state.grasps):
            self.selected = None
        self._draw(state)
        self._sync_fields(state)
        self._sync_review(state)
        self.sync_summary()

    def changed(self, i: int) -> None:
        """Sample i changed (from any client)."""
        if i == self.index:
            if self.quality.value:
                self._render_image()
            self.refresh()
        else:
            self.sync_summary()

    def sync_summary(self) -> None:
        state = self.model.state(self.index)
        negatives = sum(not g.positive for g in state.grasps)
        marks = (" · reviewed" if state.reviewed else "") + (" · **flagged**" if state.flagged else "")
        self._set(
            self.header, "content",
            f"**Sample {self.index + 1} of {len(self.model)}** `{self.model.ids[self.index]}`  \n"
            f"{len(state.grasps)} rectangles ({negatives} negative){marks}",
        )  # fmt: skip
        done, total = self.model.progress()
        self._set(self.progress_bar, "value", 100.0 * done / max(total, 1))
        self._set(self.progress_text, "content", f"Reviewed {done} / {total}")
        self._set(self.status, "content", self._status_text())

    def _status_text(self) -> str:
        session = self.app.session
        if session.readonly:
            return f"**{self.store.notice}**"
        lines = [f"`{self.store.path.name}`"]
        lines.append(f"{self.model.unsaved} samples unsaved" if self.model.dirty else "all changes saved")
        if session.last is not None:
            lines.append(f"last save {self.app.last_save_at} ({session.last.seconds:.2f} s)")
        autosave = self.app.autosave
        lines.append(f"autosave every {autosave:g} s" if autosave else "autosave off")
        return "  \n".join(lines)

    def _sync_fields(self, state: SampleState) -> None:
        if self.selected is None:
            self._set(self.selection, "content", "New rectangle: drag from one finger to the other, "
                      "or click its centre, type the values and press **Add**.")  # fmt: skip
            self._set(self.positive, "value", self.new_positive)
            if self.centre is not None:
                for name, value in zip(("cx", "cy"), self.centre, strict=True):
                    self._set(self.fields[name], "value", round(value, 1))
            return
        k = state.find(self.selected)
        grasp = state.grasps[k]
        sign = "positive" if grasp.positive else "negative"
        metric = self._metric().describe(grasp.params)
        self._set(
            self.selection,
            "content",
            f"Selected: **grasp {k}** ({sign}); drag the gizmo to move or rotate."
            + (f"  \nGripper: {metric}" if metric else ""),
        )
        for name, value in zip(PARAM_NAMES, grasp.params, strict=True):
            if not self.pending.has(name):
                self._set(
                    self.fields[name], "value", round(math.degrees(value) if name == "theta" else value, 1)
                )
        self._set(self.positive, "value", grasp.positive)

    def _metric(self) -> MetricView:
        """The metric view of the current sample (read once per sample)."""
        if self.metric is None or self.metric[0] != self.index:
            arrays = (
                self.store.image(self.index, name) for name in ("camera_K", "camera_pose", "depth_filled")
            )
            self.metric = (self.index, MetricView(*arrays))
        return self.metric[1]

    def _sync_review(self, state: SampleState) -> None:
        self._set(self.reviewed, "value", state.reviewed)
        self._set(self.flagged, "value", state.flagged)
        if not self.pending.has("note"):
            self._set(self.note, "value", state.note)

    def saved(self, report: SaveReport | None, error: str | None) -> None:
        self.sync_summary()
        if error is not None:
            self.notify(
                "Save failed", f"{error}. The edits are kept here; the next save writes them.", "red", None
            )
        elif report is not None and report.samples + report.entries:
            self.notify("Saved", f"{report.samples} samples in {report.seconds:.2f} s", "green", close=2.5)

    # ------------------------------------------------------------------------------------ browsing

    def step(self, direction: int) -> None:
        """Next (+1) or previous (-1) sample that the filter selects."""
        matches = self.model.matching(self.filter.value)
        k = np.searchsorted(matches, self.index, side="right" if direction > 0 else "left")
        k = k if direction > 0 else k - 1
        if not 0 <= k < len(matches):
            where = "after" if direction > 0 else "before"
            self.notify("No more samples", f"no sample {where} this one matches '{self.filter.value}'")
            return
        self.show(int(matches[k]))

    def step_next(self) -> None:
        self.step(1)

    def step_previous(self) -> None:
        self.step(-1)

    def _filter_changed(self, _event: Any) -> None:
        matches = self.model.matching(self.filter.value)
        if self.index in matches:
            return
        later = matches[matches > self.index]
        if len(later) or len(matches):
            self.show(int(later[0] if len(later) else matches[0]))
        else:
            self.notify("No samples", f"no sample matches '{self.filter.value}'")

    def _index_typed(self) -> None:
        i = int(self.index_field.value)
        if i != self.index and 0 <= i < len(self.model):
            self.show(i)

    def _id_typed(self) -> None:
        wanted = self.id_field.value.strip()
        if wanted in self.app.id_index:
            self.show(self.app.id_index[wanted])
        elif wanted:
            self.notify("Unknown id", f"no sample has the id {wanted!r}", "orange")

    # ------------------------------------------------------------------------------------- editing

    def _edit(self, command: Any, i: int | None = None) -> Edit:
        """Apply a command as this client; select the rectangle it adds, if any."""
        edit = self.model.apply(self.index if i is None else i, command, self.key, self.author)
        added = {g.uid for g in edit.after.grasps} - {g.uid for g in edit.before.grasps}
        if len(added) == 1:
            self.selected = added.pop()
            self.centre = None
        return edit

    def _require_selection(self) -> int:
        if self.selected is None:
            raise EditError("select a rectangle first (click it)")
        return self.selected

    def _clicked(self, event: Any) -> None:
        pixel = self.frame.hit(event.ray_origin, event.ray_direction)
        if pixel is None:
            return
        state = self.model.state(self.index)
        k = scene.pick(state.grasps, *pixel)
        if k is None:
            self.selected, self.centre = None, pixel
        else:
            self.selected, self.centre = state.grasps[k].uid, None
        self.refresh()

    def _dragged(self, event: Any) -> None:
        if event.phase == "start":
            self.finger = self.frame.pixel(*event.start_position[:2])
            return
        if self.finger is None:
            return
        end = self.frame.towards(self.client.camera.position, event.end_position) or self.finger
        grasp = Grasp.between(self.finger, end, float(self.default_jaw.value))
        if event.phase == "update":
            self._lines("/preview", scene.outline([grasp], [scene.SELECTED]), position=self.frame.origin)
            return
        self.finger = None
        for name in THICKNESS:
            self.client.scene.remove_by_name(f"/preview_{name}")
        if grasp.opening >= 2.0:
            self._edit(Create(Grasp.make(*grasp.params, positive=self.new_positive)))

    def _gizmo_moved(self, event: Any) -> None:
        uid = self.gizmo_uid
        if uid is None or event.phase != "end":
            return
        grasp = self.model.state(self.index).grasp(uid)
        cx, cy, theta = self.frame.unpose(event.target.position, event.target.wxyz)
        moved = math.hypot(cx - grasp.cx, cy - grasp.cy) > 1e-3
        turned = abs(math.remainder(theta - grasp.theta, math.pi)) > 1e-4
        if moved and turned:
            self._edit(Set(uid, cx=cx, cy=cy, theta=theta))
        elif moved:
            self._edit(Move(uid, cx, cy))
        elif turned:
            self._edit(Rotate(uid, theta))

    def _typed(self, name: str) -> None:
        value = float(self.fields[name].value)
        if name == "theta":
            value = math.radians(value)
        if self.selected is None:
            return
        grasp = self.model.state(self.index).grasp(self.selected)
        if not math.isclose(getattr(grasp, name), value, abs_tol=1e-3):
            self._edit(Set(self.selected, **{name: value}))
        if name == "jaw":
            self.default_jaw.value = round(value, 2)

    def _sign_changed(self, event: Any) -> None:
        if self.selected is None:
            self.new_positive = bool(event.target.value)
        else:
            grasp = self.model.state(self.index).grasp(self.selected)
            if grasp.positive != event.target.value:
                self._edit(Toggle(self.selected))

    def _action(self, event: Any) -> None:
        {"Add": self.add, "Duplicate": self.duplicate, "Delete": self.delete}[event.target.value]()

    def add(self) -> None:
        """A rectangle from the typed values (centre from the last click on an empty spot)."""
        v = {name: float(field.value) for name, field in self.fields.items()}
        self._edit(Create(Grasp.make(v["cx"], v["cy"], math.radians(v["theta"]), v["opening"], v["jaw"],
                                     positive=self.new_positive)))  # fmt: skip

    def duplicate(self) -> None:
        self._edit(Duplicate(self._require_selection()))

    def delete(self) -> None:
        self._edit(Delete(self._require_selection()))
        self.selected = None

    def toggle_sign(self) -> None:
        self._edit(Toggle(self._require_selection()))

    def deselect(self) -> None:
        self.selected = self.centre = None
        self.refresh()

    def copy_previous(self) -> None:
        if self.index == 0:
            raise EditError("the first sample has no previous sample")
        source = self.model.state(self.index - 1).grasps
        if not source:
            raise EditError(f"sample {self.index - 1} has no rectangles to copy")
        self._edit(CopyFrom(source, self.model.ids[self.index - 1]))

    def _note_typed(self) -> None:
        if self.note.value != self.model.state(self.index).note:
            self._edit(Review(note=self.note.value))

    def toggle_flag(self) -> None:
        self._edit(Review(flagged=not self.model.state(self.index).flagged))

    def reviewed_next(self) -> None:
        if not self.model.state(self.index).reviewed:
            self._edit(Review(reviewed=True))
        self.step(1)

    def undo(self) -> None:
        self._history(self.model.undo, "Undo", "undo")

    def redo(self) -> None:
        self._history(self.model.redo, "Redo", "redo")

    def _history(self, step: Callable, title: str, verb: str) -> None:
        edit = step(self.key, self.author)
        if edit is None:
            self.notify(title, f"nothing to {verb}")
            return
        if edit.sample != self.index:
            self.show(edit.sample)
        self.notify(title, f"{edit.what} (sample {edit.sample})", close=2.5)

    def save(self) -> None:
        if self.model.readonly:
            raise EditError("the file is open read-only")
        self._set(self.status, "content", "saving ...")
        self.app.session.request_save()
