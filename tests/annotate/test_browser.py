"""The annotator driven through headless Chromium: draw, save, and two browsers editing one file."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from playwright.sync_api import Page, expect

from annotate import scene
from graspdata.format import GraspFile
from graspdata.validate import validate_file

pytestmark = pytest.mark.browser

SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "img" / "annotator.png"
VIEWPORT = {"width": 1280, "height": 720}


def open_view(app, browser, n: int = 1) -> tuple[Page, object]:
    """A page connected to the annotator, and its server-side view, once the view is built and fitted."""
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(app.url)
    assert app.wait_for(lambda: len(app.views) >= n, 30), "the browser never connected"
    view = max(app.views.values(), key=lambda v: v.key)
    box = page.locator("canvas").first.bounding_box()
    assert app.wait_for(lambda: abs(view.canvas.fitted[0] - box["width"] / box["height"]) < 1e-2, 30)
    return page, view


def screen_of(page: Page, view, u: float, v: float) -> tuple[float, float]:
    """Where pixel (u, v) of the image appears on the page (camera straight above the image)."""
    box = page.locator("canvas").first.bounding_box()
    camera = view.client.camera
    x, y, _ = view.canvas.frame.world(u, v) - np.asarray(camera.look_at)
    per_unit = (box["height"] / 2) / (abs(camera.position[2]) * math.tan(camera.fov / 2))
    return box["x"] + box["width"] / 2 + x * per_unit, box["y"] + box["height"] / 2 + y * per_unit


def drag(page: Page, view, a: tuple[float, float], b: tuple[float, float], steps: int = 8) -> None:
    """Drag on the image from pixel a to pixel b."""
    (xa, ya), (xb, yb) = screen_of(page, view, *a), screen_of(page, view, *b)
    page.mouse.move(xa, ya)
    page.mouse.down()
    page.mouse.move(xb, yb, steps=steps)
    page.mouse.up()


def keep_screenshot(png: bytes) -> None:
    """Write the README's screenshot, unless the committed one shows the same picture (no churn).

    The same picture: after a slight blur, under 0.1% of the pixels differ visibly. Each run drags by a pixel
    more or less, which moves every edge a little; a changed panel or colour differs on far more pixels.
    """
    new = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    old = cv2.imread(str(SCREENSHOT)) if SCREENSHOT.exists() else None
    if old is not None and old.shape == new.shape:
        blurred = [cv2.GaussianBlur(image.astype(np.float32), (0, 0), 2) for image in (old, new)]
        if (np.abs(blurred[0] - blurred[1]).max(-1) > 24).mean() < 1e-3:
            return
    SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
    SCREENSHOT.write_bytes(png)


def count(app, i: int) -> int:
    return len(app.session.model.state(i).grasps)


def test_drag_a_rectangle_save_and_screenshot(browser, serve, make_file, tmp_path):
    path = make_file(tmp_path / "set.h5", size=(240, 320))
    app = serve(path)
    page, view = open_view(app, browser)
    before = count(app, 0)
    drag(page, view, (100, 150), (180, 110))
    assert app.wait_for(lambda: count(app, 0) == before + 1, 15)
    new = app.session.model.state(0).grasps[-1]
    assert (new.cx, new.cy) == pytest.approx((140, 130), abs=2.5)
    assert new.opening == pytest.approx(math.hypot(80, 40), abs=3)
    assert math.degrees(new.theta) == pytest.approx(math.degrees(math.atan2(40, 80)), abs=2)
    assert new.positive and view.selected == new.uid
    expect(page.get_by_text(f"{before + 1} rectangles")).to_be_visible()

    page.get_by_role("checkbox", name="Quality label").check()
    page.locator(".mantine-Notification-closeButton").first.click()  # the software-WebGL notice
    expect(page.locator(".mantine-Notification-root")).to_have_count(0)
    shot = page.screenshot()
    assert 10_000 < len(shot) < 1_000_000
    keep_screenshot(shot)

    page.get_by_role("button", name="Save").click()
    assert app.session.wait_saved(1, 30)
    assert app.session.last.samples == 1
    expect(page.get_by_text("all changes saved")).to_be_visible()
    with GraspFile(path) as f:
        g = f.grasps(0)
        assert len(g) == before + 1
        np.testing.assert_allclose(g.params[-1, :2], (new.cx, new.cy), atol=1e-3)
    assert validate_file(path) == []
    page.close()


def test_two_browsers_see_each_others_edits_and_none_is_lost(browser, serve, grasp_file):
    app = serve(grasp_file)
    page_a, view_a = open_view(app, browser, 1)
    page_b, view_b = open_view(app, browser, 2)
    assert view_a is not view_b
    n = count(app, 0)

    drag(page_a, view_a, (30, 30), (60, 40))
    assert app.wait_for(lambda: count(app, 0) == n + 1, 15)
    expect(page_b.get_by_text(f"{n + 1} rectangles")).to_be_visible()  # A's edit shows up in B

    # Interleaved gestures from both browsers: both rectangles arrive.
    (a0, a1), (b0, b1) = (
        (screen_of(page_a, view_a, 20, 70), screen_of(page_a, view_a, 50, 80)),
        (
            screen_of(page_b, view_b, 90, 20),
            screen_of(page_b, view_b, 110, 40),
        ),
    )
    page_a.mouse.move(*a0)
    page_b.mouse.move(*b0)
    page_a.mouse.down()
    page_b.mouse.down()
    page_a.mouse.move(*a1, steps=4)
    page_b.mouse.move(*b1, steps=4)
    page_b.mouse.up()
    page_a.mouse.up()
    assert app.wait_for(lambda: count(app, 0) == n + 3, 15)
    for page in (page_a, page_b):
        expect(page.get_by_text(f"{n + 3} rectangles")).to_be_visible()

    page_b.keyboard.press("Control+z")  # B undoes its own rectangle only
    assert app.wait_for(lambda: count(app, 0) == n + 2, 15)
    expect(page_a.get_by_text(f"{n + 2} rectangles")).to_be_visible()
    centres = [(round(g.cx), round(g.cy)) for g in app.session.model.state(0).grasps[n:]]
    assert centres == [(45, 35), (35, 75)]

    page_a.keyboard.press("Control+Enter")  # save from A
    assert app.session.wait_saved(1, 30)
    with GraspFile(grasp_file) as f:
        assert len(f.grasps(0)) == n + 2
    log = app.session.store.log()
    a, b = f"client {view_a.key}", f"client {view_b.key}"
    assert [e.client for e in log] == [a, b, a, b]  # B let go first
    assert log[-1].action.startswith("undo: create")
    assert validate_file(grasp_file) == []


def test_select_move_type_keys_filter_and_review(browser, serve, make_file, tmp_path):
    path = make_file(tmp_path / "set.h5", size=(240, 320))
    app = serve(path)
    page, view = open_view(app, browser)
    model = app.session.model
    grasps = model.state(0).grasps
    target = grasps[scene.pick(grasps, grasps[0].cx, grasps[0].cy)]

    page.mouse.click(*screen_of(page, view, target.cx, target.cy))
    assert app.wait_for(lambda: view.selected == target.uid, 15)
    expect(page.get_by_role("textbox", name="opening (px)")).to_have_value(str(round(target.opening, 1)))

    # The gizmo's x arrow lies along the closing axis: drag it 20 px further along that axis.
    along = np.array([math.cos(target.theta), -math.sin(target.theta)])
    grab = np.array([target.cx, target.cy]) + 0.8 * 0.12 * view.canvas.frame.scale * along
    drag(page, view, tuple(grab), tuple(grab + 20 * along))
    assert app.wait_for(lambda: model.state(0).grasps[0].cx != target.cx, 15)
    moved = model.state(0).grasps[0]
    assert (moved.cx, moved.cy) == pytest.approx(tuple(np.array([target.cx, target.cy]) + 20 * along), abs=2)
    assert moved.theta == pytest.approx(target.theta, abs=1e-3)

    field = page.get_by_role("textbox", name="opening (px)")
    field.fill("40")
    assert app.wait_for(lambda: model.state(0).grasps[0].opening == 40.0, 15)
    page.mouse.click(5, 5)  # off the image: focus leaves the field, nothing is selected or drawn

    page.keyboard.press("t")
    assert app.wait_for(lambda: model.state(0).grasps[0].positive is not target.positive, 15)
    page.keyboard.press("c")
    assert app.wait_for(lambda: len(model.state(0).grasps) == len(grasps) + 1, 15)
    page.keyboard.press("Delete")
    assert app.wait_for(lambda: len(model.state(0).grasps) == len(grasps), 15)
    page.keyboard.press("r")
    assert app.wait_for(lambda: view.index == 1 and model.state(0).reviewed, 15)
    expect(page.get_by_text("Reviewed 1 / 5")).to_be_visible()

    page.get_by_role("combobox", name="Filter").click()
    page.get_by_role("option", name="no grasps").click()
    assert app.wait_for(lambda: view.index == 2, 15)
    page.mouse.click(5, 5)  # hotkeys are ignored while a field has the focus
    page.keyboard.press("v")  # copy all from the previous sample
    assert app.wait_for(lambda: len(model.state(2).grasps) == len(model.state(1).grasps), 15)
    page.keyboard.press("Control+z")
    assert app.wait_for(lambda: len(model.state(2).grasps) == 0, 15)
    page.get_by_role("button", name="Redo").click()
    assert app.wait_for(lambda: len(model.state(2).grasps) == len(model.state(1).grasps), 15)

    page.mouse.click(*screen_of(page, view, 20, 200))  # an empty spot: the centre of a typed rectangle
    expect(page.get_by_role("textbox", name="centre v (px)")).to_have_value("200")
    page.get_by_role("textbox", name="theta (deg)").fill("30")
    page.get_by_role("button", name="Add").click()
    assert app.wait_for(lambda: len(model.state(2).grasps) == len(model.state(1).grasps) + 1, 15)
    typed = model.state(2).grasps[-1]
    assert (typed.cx, typed.cy, math.degrees(typed.theta)) == pytest.approx((20, 200, 30), abs=0.6)
    actions = [e.action.split(" ")[0] for e in model.snapshot().log]
    assert actions == [
        "move",
        "set",
        "mark",
        "duplicate",
        "delete",
        "mark",
        "copy",
        "undo:",
        "redo:",
        "create",
    ]


def test_a_failing_save_shows_in_the_page_and_keeps_the_edits(browser, serve, grasp_file, monkeypatch):
    app = serve(grasp_file)
    page, view = open_view(app, browser)
    n = count(app, 0)
    drag(page, view, (30, 30), (60, 40))
    assert app.wait_for(lambda: count(app, 0) == n + 1, 15)

    def broken(snapshot):
        raise KeyError("quality")  # what saving a lazy file used to raise in the saver thread

    monkeypatch.setattr(app.session.store, "save", broken)
    page.get_by_role("button", name="Save").click()
    assert app.session.wait_saved(1, 30)
    expect(page.get_by_text("Save failed", exact=True)).to_be_visible()
    expect(page.get_by_text("save failed (KeyError: 'quality'", exact=False)).to_be_visible()
    assert app.session.model.dirty and count(app, 0) == n + 1

    monkeypatch.undo()
    page.get_by_role("button", name="Save").click()  # the saver is still alive
    assert app.session.wait_saved(2, 30)
    expect(page.get_by_text("all changes saved")).to_be_visible()
    with GraspFile(grasp_file) as f:
        assert len(f.grasps(0)) == n + 1


def test_a_lazy_file_opens_read_only_with_its_reason_in_the_page(browser, serve, grasp_file, tmp_path):
    from graspdata.cli import main

    lazy = tmp_path / "lazy.h5"
    expand = ["expand", str(grasp_file), "--scheme", "scene-5deg", "--step", "90", "--lazy", "-o", str(lazy)]
    assert main([*expand, "--quiet"]) == 0
    app = serve(lazy)
    page, _ = open_view(app, browser)
    expect(page.get_by_text("Read-only", exact=True)).to_be_visible()
    expect(page.get_by_text("lazy expansion", exact=False).first).to_be_visible()
    expect(page.get_by_role("button", name="Save")).to_be_disabled()
