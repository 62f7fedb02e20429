"""Model-assisted labelling in headless Chromium: a proposal accepted with one key is a label in the saved
file, byte for byte as the rectangle a drag draws, and the edit log names the model; a click picks one of
several proposals; O opens the label for editing, and a move makes it count as edited."""

from __future__ import annotations

import json
import math
import shutil
import sys

import h5py
import numpy as np
import pytest
from playwright.sync_api import expect

from annotate import scene
from annotate.model import Grasp
from annotate.proposals import Proposals
from annotate.proposer import ProposalService, cache_path
from graspdata.info import file_info
from graspdata.validate import validate_file
from tests.annotate.test_browser import drag, open_view, screen_of
from train.bundle import Bundle

pytestmark = pytest.mark.browser
FIELDS = ("params", "corners", "positive", "instance", "score", "angle_bin")


def proposer(tiny, path) -> ProposalService:
    """The tiny cascade with the oracle detector (its 2-step detector finds nothing), on one thread."""
    command = [sys.executable, "-m", "evaluate", "propose", "--model", str(tiny.bundle), "--data", str(path),
               "--detector", "oracle", "--threads", "1"]  # fmt: skip
    with h5py.File(path) as f:
        ids = [s.decode() for s in f["samples/id"][:]]
    return ProposalService(tiny.bundle, path, ids, command=command)


def free_point(proposal, others) -> tuple[float, float]:
    """A pixel inside the proposal where it is what a click picks (the smallest rectangle under it wins)."""
    cx, cy, theta, opening, jaw = proposal.params
    along, across = (
        np.array([math.cos(theta), -math.sin(theta)]),
        np.array([math.sin(theta), math.cos(theta)]),
    )
    rectangles = [Grasp(*proposal.params), *others]
    for a in np.linspace(-0.45, 0.45, 19) * opening:
        for b in np.linspace(-0.4, 0.4, 5) * jaw:
            u, v = np.array([cx, cy]) + a * along + b * across
            if scene.pick(rectangles, u, v) == 0:
                return float(u), float(v)
    pytest.fail("other rectangles cover the whole proposal")


def silent(path) -> ProposalService:
    """A proposer that answers nothing: the test puts the proposals into its cache itself."""
    head = json.dumps({"model": "ab" * 32, "key": "12" * 32})
    command = [sys.executable, "-c", f"import sys; print({head!r}, flush=True); sys.stdin.read()"]
    with h5py.File(path) as f:
        ids = [s.decode() for s in f["samples/id"][:]]
    return ProposalService(path, path, ids, cache=False, command=command)


def rows(path, k: int) -> dict[str, bytes]:
    with h5py.File(path) as f:
        return {name: f[f"grasps/{name}"][k].tobytes() for name in FIELDS}


def test_accept_a_proposal_with_one_key_save_and_compare_bytes(browser, serve, tiny, tmp_path):
    path = shutil.copy(tiny.data, tmp_path / "set.h5")
    service = proposer(tiny, path)
    model_id = Bundle(tiny.bundle).content_id()
    assert service.model == model_id
    app = serve(path, proposer=service)
    page, view = open_view(app, browser)
    model = app.session.model
    assert app.wait_for(lambda: service.get(0) is not None and view.canvas.score_labels >= 2, 60)
    total = len(service.get(0).grasps)
    assert total >= 2  # the object's grasp and its alternatives
    expect(page.get_by_text(f"{total} of {total} open", exact=False)).to_be_visible()
    best = service.get(0).grasps[0]
    n = len(model.state(0).grasps)

    page.mouse.click(*screen_of(page, view, 2, 2))  # the corner of the image: focus on the page
    page.keyboard.press("g")
    assert app.wait_for(lambda: len(model.state(0).grasps) == n + 1, 15)
    expect(page.get_by_text(f"{total - 1} of {total} open", exact=False)).to_be_visible()  # a label now
    accepted = model.state(0).grasps[-1]
    assert accepted.positive and accepted.params == Grasp.make(*best.params).params
    assert accepted.instance == 1  # the object under its centre, as for a drawn rectangle
    page.keyboard.press("Control+Enter")
    assert app.session.wait_saved(1, 30)
    with h5py.File(path) as f:
        actions = [a.decode() for a in f["annotations/log/action"][:]]
    assert actions[0].startswith(f"accept proposal 1 of model {model_id}: create positive grasp {n} at")
    assert validate_file(path) == []
    assert cache_path(path).is_file()  # computed proposals survive a restart

    view.selected = None
    page.keyboard.press("Control+z")  # undone: the proposal is open again
    assert app.wait_for(lambda: len(model.state(0).grasps) == n, 15)
    expect(page.get_by_text(f"{total} of {total} open", exact=False)).to_be_visible()


def test_an_accepted_proposal_is_stored_as_the_rectangle_a_drag_draws(browser, serve, tiny, tmp_path):
    path = shutil.copy(tiny.data, tmp_path / "set.h5")
    service = silent(path)
    app = serve(path, proposer=service)
    page, view = open_view(app, browser)
    model = app.session.model
    n = len(model.state(0).grasps)
    drag(page, view, (20, 30), (44, 22))  # drawn by hand, the way test_browser draws
    assert app.wait_for(lambda: len(model.state(0).grasps) == n + 1, 15)
    drawn = model.state(0).grasps[-1]
    found = {"sample": 0, "id": model.ids[0], "model": service.model, "key": service.key,
             "grasps": [[*drawn.params, 0.9]]}  # fmt: skip
    service.cache.put(0, Proposals.from_record(found))  # the model proposes exactly the drawn rectangle
    app.submit(lambda: app._proposed(0))
    assert app.wait_for(lambda: view.proposals.current == 1, 15)
    page.keyboard.press("Escape")
    page.keyboard.press("g")
    assert app.wait_for(lambda: len(model.state(0).grasps) == n + 2, 15)
    page.keyboard.press("Control+Enter")
    assert app.session.wait_saved(1, 30)
    with h5py.File(path) as f:
        offsets = f["grasps/offsets"][:]
        actions = [a.decode() for a in f["annotations/log/action"][:]]
    assert actions[0].startswith(f"create positive grasp {n} at") and actions[1].startswith(
        "accept proposal 1"
    )
    assert rows(path, offsets[1] - 2) == rows(path, offsets[1] - 1)  # every array, byte for byte
    assert validate_file(path) == []


def _assisted(browser, serve, tiny, tmp_path):
    """A copy of the tiny file served with the tiny bundle's proposer, and a browser's view of it."""
    path = shutil.copy(tiny.data, tmp_path / "set.h5")
    service = proposer(tiny, path)
    app = serve(path, proposer=service)
    return (path, service, app, *open_view(app, browser))


def test_o_opens_the_label_for_editing_and_a_move_makes_it_edited(browser, serve, tiny, tmp_path):
    path, service, app, page, view = _assisted(browser, serve, tiny, tmp_path)
    model = app.session.model
    assert app.wait_for(lambda: service.get(0) is not None and view.proposals.current == 1, 60)
    page.mouse.click(*screen_of(page, view, 2, 2))
    n = len(model.state(0).grasps)
    page.keyboard.press("o")
    assert app.wait_for(lambda: len(model.state(0).grasps) == n + 1, 15)
    opened = model.state(0).grasps[-1]
    assert app.wait_for(lambda: view.selected == opened.uid, 15)  # selected, with its gizmo
    along = np.array([math.cos(opened.theta), -math.sin(opened.theta)])
    grab = np.array([opened.cx, opened.cy]) + 0.8 * 0.12 * view.canvas.frame.scale * along
    drag(page, view, tuple(grab), tuple(grab + 6 * along))
    assert app.wait_for(lambda: model.state(0).grasps[-1].cx != opened.cx, 15)
    page.keyboard.press("Control+Enter")
    assert app.session.wait_saved(1, 30)
    origins = file_info(path)["label_origins"]
    assert (origins["accepted"], origins["edited"], origins["by_hand"]) == (0, 1, 0)


def test_click_a_proposal_mark_it_negative_and_browse_by_uncertainty(browser, serve, tiny, tmp_path):
    _, service, app, page, view = _assisted(browser, serve, tiny, tmp_path)
    model = app.session.model
    assert app.wait_for(lambda: service.pending() == 0 and all(service.get(i) for i in range(8)), 120)
    worst = max(range(8), key=lambda i: (service.cache.uncertainties()[i], -i))

    page.get_by_role("combobox", name="Filter").click()
    page.get_by_role("option", name="most uncertain first").click()
    assert app.wait_for(lambda: view.index == worst, 15)
    first, second, *rest = service.get(worst).grasps  # at least two: the click must pick the second
    others = [*model.state(worst).grasps, *(Grasp(*p.params) for p in (first, *rest))]
    assert app.wait_for(lambda: view.proposals.current == 1, 15)  # the panel follows the image a moment later
    page.mouse.click(*screen_of(page, view, *free_point(second, others)))
    assert app.wait_for(lambda: view.proposals.current == second.rank and view.selected is None, 15)
    n = len(model.state(worst).grasps)
    page.keyboard.press("b")
    assert app.wait_for(lambda: len(model.state(worst).grasps) == n + 1, 15)
    marked = model.state(worst).grasps[-1]
    assert marked.positive is False and marked.params == Grasp.make(*second.params).params
    page.keyboard.press("r")  # reviewed: the next is the most uncertain of the rest
    rest = sorted((i for i in range(8) if i != worst), key=lambda i: (-service.cache.uncertainties()[i], i))
    assert app.wait_for(lambda: view.index == rest[0], 15)
