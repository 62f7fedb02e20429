"""The annotator's server without a browser: what it does when it stops."""

from __future__ import annotations

import ast
from pathlib import Path

from annotate import widgets
from annotate.app import Annotator
from annotate.model import Set
from annotate.session import Session
from annotate.widgets import Pending
from graspdata.format import GraspFile


class TypingView:
    """A browser's view reduced to what the server's close uses: values waiting for the pause in typing."""

    def __init__(self, app: Annotator):
        self.pending = Pending(app.submit)


def test_a_value_typed_just_before_stopping_is_applied_and_saved(grasp_file, monkeypatch):
    monkeypatch.setattr(widgets, "TYPING_PAUSE", 3600.0)  # the pause never ends before the server stops
    app = Annotator(Session(grasp_file), port=0, autosave=None)
    uid = app.session.model.state(0).grasps[0].uid
    typing = app.views[-1] = TypingView(app)
    typing.pending.put("opening", lambda: app.session.model.apply(0, Set(uid, opening=41.0)))
    report = app.close()
    assert report is not None and report.samples == 1
    with GraspFile(grasp_file) as f:
        assert f.grasps(0).params[0, 3] == 41.0


def test_the_views_never_import_the_app():
    """One direction: the app builds views and hands them a Host; no view module knows annotate.app."""
    package = Path(__file__).resolve().parents[2] / "annotate"
    for path in package.rglob("*.py"):
        if path.name in ("app.py", "cli.py"):
            continue
        tree = ast.parse(path.read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        assert "annotate.app" not in imported, path
