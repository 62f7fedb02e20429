"""The picture in one browser: the sample's image, its rectangles, the gizmo, and the View folder (depth,
quality overlay, top view). Gestures on the image reach the rectangle panel as pixels, through callbacks."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from annotate import scene
from annotate.model import Grasp, SampleState, params_of
from annotate.proposals import Proposal
from annotate.scene import ImageFrame
from annotate.widgets import Viewer
from graspdata.labels import label_maps

THICKNESS = {"edges": 3.0, "fingers": 6.0, "axis": 2.0, "proposals": 2.5}
FOV = math.radians(25)
MIN_OPENING = 2.0  # px: a shorter drag draws nothing


@dataclass(frozen=True)
class Gestures:
    """What the canvas calls back: a click, a drawn rectangle, a gizmo let go, and the jaw of new rectangles."""

    clicked: Callable[[tuple[float, float]], None]  # pixel
    drawn: Callable[[Grasp], None]
    released: Callable[[int, float, float, float], None]  # uid, cx, cy, theta
    jaw: Callable[[], float]


class Canvas:
    """The 3-D scene of one browser, looking straight down on the image."""

    def __init__(self, view: Viewer, frame: ImageFrame, gestures: Gestures):
        self.view, self.frame, self.gestures = view, frame, gestures
        self.client = view.client
        self.finger: tuple[float, float] | None = None  # where the current drag started
        self.gizmo: viser.TransformControlsHandle | None = None
        self.gizmo_uid: int | None = None
        self.fitted = (0.0, 0.0)  # (aspect, camera z) of the last top view
        self.score_labels = 0  # how many proposal score labels are shown
        w, h = frame.extent
        blank = np.zeros((*frame.size, 3), np.uint8)
        self.image = self.client.scene.add_image(
            "/image", blank, w, h, format="jpeg", jpeg_quality=92, cast_shadow=False, receive_shadow=False
        )
        view.bind(self.image.on_click, self._clicked)
        view.bind(self.image.on_drag, self._dragged)
        view.bind(self.client.camera.on_update, self._camera_moved, flush=False)

    def add_view_folder(self, gui: viser.GuiApi) -> None:
        """The View folder: what the picture shows."""
        with gui.add_folder("View"):
            self.depth = gui.add_checkbox("Depth", False, hint="show depth instead of RGB")
            self.quality = gui.add_checkbox("Quality label", False, hint="overlay the quality label")
            reset = gui.add_button("Top view")
        self.view.bind(self.depth.on_update, lambda e: self.render())
        self.view.bind(self.quality.on_update, lambda e: self.render())
        self.view.bind(reset.on_click, lambda e: self.top_view())

    # -------------------------------------------------------------------------------------------- camera

    def top_view(self) -> None:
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

    # ------------------------------------------------------------------------------------------- drawing

    def render(self) -> None:
        """Draw the shown sample's picture: RGB or depth, with the quality label overlaid when asked."""
        view = self.view
        rgb = view.store.image(view.index, "rgb")
        depth = view.store.image(view.index, "depth") if self.depth.value else None
        quality = None
        if self.quality.value:
            grasps = view.model.state(view.index).grasps
            positive = np.asarray([g.positive for g in grasps], bool)
            quality = label_maps(params_of(grasps), positive, self.frame.size, view.store.quality_mode)[0]
        self.image.image = scene.picture(rgb, depth, quality)

    def draw(self, state: SampleState) -> None:
        """The rectangles of the shown sample, the selected one with the gizmo, and a clicked centre."""
        selected, centre = self.view.selected, self.view.centre
        others = [g for g in state.grasps if g.uid != selected]
        self._lines("/grasps", scene.outline(others), position=self.frame.origin)
        self._draw_gizmo(state)
        if centre is not None and selected is None:
            marker = scene.cross(*centre, size=max(3.0, self.frame.scale / 60))
            colours = np.full((*marker.shape[:2], 3), scene.SELECTED, np.uint8)
            self._lines("/centre", {"axis": (marker, colours)}, position=self.frame.origin)
        else:
            self.client.scene.remove_by_name("/centre_axis")

    def draw_proposals(self, shown: list[Proposal], current: int | None) -> None:
        """A model's open proposals, dashed, each with its rank and score; the one the keys act on in white."""
        colours = [scene.PROPOSED_NEXT if p.rank == current else scene.PROPOSED for p in shown]
        params = np.asarray([p.params for p in shown], np.float64).reshape(-1, 5)
        self._lines("/proposals", {"proposals": scene.dashed(params, colours)}, position=self.frame.origin)
        for k, p in enumerate(shown):
            self.client.scene.add_label(
                f"/proposal_score_{k}", f"#{p.rank} {p.score:.2f}", position=self.frame.world(p.params[0], p.params[1], 3 * scene.LIFT),
                font_screen_scale=0.8, anchor="bottom-center",
            )  # fmt: skip
        for k in range(len(shown), self.score_labels):
            self.client.scene.remove_by_name(f"/proposal_score_{k}")
        self.score_labels = len(shown)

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

    def _draw_gizmo(self, state: SampleState) -> None:
        selected = self.view.selected
        if selected is None:
            if self.gizmo is not None:
                self.gizmo.remove()
                self.gizmo = self.gizmo_uid = None
            return
        grasp = state.grasp(selected)
        position, wxyz = self.frame.pose(grasp)
        if self.gizmo is None or self.gizmo_uid != selected:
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
            self.gizmo_uid = selected
            self.view.bind(self.gizmo.on_update, self._gizmo_moved)
        else:
            self.gizmo.position, self.gizmo.wxyz = position, wxyz
        self._lines("/gizmo/rect", scene.local_outline(grasp))

    # ------------------------------------------------------------------------------------------ gestures

    def _clicked(self, event: Any) -> None:
        pixel = self.frame.hit(event.ray_origin, event.ray_direction)
        if pixel is not None:
            self.gestures.clicked(pixel)

    def _dragged(self, event: Any) -> None:
        """Press at one finger, drag to the other: a preview while dragging, a rectangle on release."""
        if event.phase == "start":
            self.finger = self.frame.pixel(*event.start_position[:2])
            return
        if self.finger is None:
            return
        end = self.frame.towards(self.client.camera.position, event.end_position) or self.finger
        grasp = Grasp.between(self.finger, end, self.gestures.jaw())
        if event.phase == "update":
            self._lines("/preview", scene.outline([grasp], [scene.SELECTED]), position=self.frame.origin)
            return
        self.finger = None
        for name in THICKNESS:
            self.client.scene.remove_by_name(f"/preview_{name}")
        if grasp.opening >= MIN_OPENING:
            self.gestures.drawn(grasp)

    def _gizmo_moved(self, event: Any) -> None:
        if self.gizmo_uid is not None and event.phase == "end":
            cx, cy, theta = self.frame.unpose(event.target.position, event.target.wxyz)
            self.gestures.released(self.gizmo_uid, cx, cy, theta)
