"""Model-assisted labelling in headless Chromium: a proposal accepted with one key is a label in the saved
file, byte for byte as a hand-made rectangle of the same values, and the edit log names the model."""

from __future__ import annotations

import math
import shutil
import sys

import h5py
import numpy as np
import pytest
from playwright.sync_api import expect

from annotate import scene
from annotate.model import Grasp
from annotate.proposer import ProposalService, cache_path
from graspdata.validate import validate_file
from tests.annotate.test_browser import open_view, screen_of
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


def free_point(proposal, labels) -> tuple[float, float]:
    """A pixel inside the proposal that no label covers (the smallest rectangle under the pointer wins)."""
    cx, cy, theta, opening, jaw = proposal.params
    along, across = (
        np.array([math.cos(theta), -math.sin(theta)]),
        np.array([math.sin(theta), math.cos(theta)]),
    )
    for a in np.linspace(-0.45, 0.45, 19) * opening:
        for b in np.linspace(-0.4, 0.4, 5) * jaw:
            u, v = np.array([cx, cy]) + a * along + b * across
            if scene.pick(labels, u, v) is None:
                return float(u), float(v)
    pytest.fail("labels cover the whole proposal")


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
    assert app.wait_for(lambda: service.get(0) is not None and view.canvas.score_labels >= 1, 60)
    expect(page.get_by_text("1 of 1 open", exact=False)).to_be_visible()
    best = service.get(0).grasps[0]
    n = len(model.state(0).grasps)

    page.mouse.click(*screen_of(page, view, 2, 2))  # the corner of the image: focus on the page
    page.keyboard.press("g")
    assert app.wait_for(lambda: len(model.state(0).grasps) == n + 1, 15)
    expect(page.get_by_text("0 of 1 open", exact=False)).to_be_visible()  # a label now: no longer proposed
    accepted = model.state(0).grasps[-1]
    assert accepted.positive and accepted.params == Grasp.make(*best.params).params

    assert accepted.instance == 1  # the object under its centre, as for a drawn rectangle

    # The same values made by hand, through the path the Add button and a drag take.
    app.submit(lambda: view.edit(view.rectangle.new_rectangle(*best.params)))
    assert app.wait_for(lambda: len(model.state(0).grasps) == n + 2, 15)
    page.keyboard.press("Control+Enter")
    assert app.session.wait_saved(1, 30)
    with h5py.File(path) as f:
        offsets = f["grasps/offsets"][:]
        actions = [a.decode() for a in f["annotations/log/action"][:]]
    assert rows(path, offsets[1] - 2) == rows(path, offsets[1] - 1)
    assert actions[0].startswith(f"accept proposal 1 of model {model_id}: create positive grasp {n} at")
    assert actions[1].startswith(f"create positive grasp {n + 1} at")
    assert validate_file(path) == []
    assert cache_path(path).is_file()  # computed proposals survive a restart

    view.selected = None
    page.keyboard.press("Control+z")  # both undone: the proposal is open again
    page.keyboard.press("Control+z")
    assert app.wait_for(lambda: len(model.state(0).grasps) == n, 15)
    expect(page.get_by_text("1 of 1 open", exact=False)).to_be_visible()


def test_click_a_proposal_mark_it_negative_and_browse_by_uncertainty(browser, serve, tiny, tmp_path):
    path = shutil.copy(tiny.data, tmp_path / "set.h5")
    service = proposer(tiny, path)
    app = serve(path, proposer=service)
    page, view = open_view(app, browser)
    model = app.session.model
    assert app.wait_for(lambda: service.pending() == 0 and all(service.get(i) for i in range(8)), 120)
    worst = max(range(8), key=lambda i: (service.cache.uncertainties()[i], -i))

    page.get_by_role("combobox", name="Filter").click()
    page.get_by_role("option", name="most uncertain first").click()
    assert app.wait_for(lambda: view.index == worst, 15)
    proposal = service.get(worst).grasps[0]
    page.mouse.click(*screen_of(page, view, *free_point(proposal, model.state(worst).grasps)))
    assert app.wait_for(lambda: view.proposals.current == 1 and view.selected is None, 15)
    n = len(model.state(worst).grasps)
    page.keyboard.press("b")
    assert app.wait_for(lambda: len(model.state(worst).grasps) == n + 1, 15)
    assert model.state(worst).grasps[-1].positive is False
    page.keyboard.press("r")  # reviewed: the next is the most uncertain of the rest
    rest = sorted((i for i in range(8) if i != worst), key=lambda i: (-service.cache.uncertainties()[i], i))
    assert app.wait_for(lambda: view.index == rest[0], 15)
