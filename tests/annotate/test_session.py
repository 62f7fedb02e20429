"""The saver thread: a failing save reaches the listeners (the pages) as an error and loses no edit."""

from __future__ import annotations

import pytest

from annotate.model import Create, Grasp
from annotate.session import Session
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile


@pytest.mark.parametrize(
    "failure", [KeyError("quality"), RuntimeError("disk on fire"), GraspDataError("cannot save (disk full)")]
)
def test_a_failing_save_is_reported_and_the_saver_survives_with_the_edits(grasp_file, monkeypatch, failure):
    session = Session(grasp_file)
    heard = []
    session.on_save(lambda report, error: heard.append((report, error)))
    session.start(autosave=None)
    session.model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)))

    def broken(snapshot):
        raise failure

    monkeypatch.setattr(session.store, "save", broken)
    session.request_save()
    assert session.wait_saved(1, 10)
    report, error = heard[0]
    assert report is None and str(failure.args[0]) in error
    assert "\n" not in error
    assert session.model.dirty and session.model.unsaved == 1  # kept in memory

    monkeypatch.undo()
    session.request_save()  # the saver thread is still there
    assert session.wait_saved(2, 10)
    assert heard[1][1] is None and heard[1][0].samples == 1 and not session.model.dirty
    session.close()
    with GraspFile(grasp_file) as f:
        assert len(f.grasps(2)) == 1


def test_a_failing_save_on_exit_is_one_line_error(grasp_file, monkeypatch):
    session = Session(grasp_file)
    session.model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)))
    monkeypatch.setattr(session.store, "_write", lambda out, snapshot: {}["quality"])
    with pytest.raises(GraspDataError, match=r"save failed \(KeyError: 'quality'"):
        session.close()
    assert sorted(p.name for p in grasp_file.parent.iterdir()) == [grasp_file.name]
