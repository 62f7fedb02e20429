"""The edit model and its store without a browser: edits, undo/redo, saves, reloads."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from annotate.model import (
    Annotations,
    CopyFrom,
    Create,
    Delete,
    Duplicate,
    EditError,
    Grasp,
    Move,
    Review,
    Rotate,
    Set,
    Toggle,
)
from annotate.session import Session
from annotate.store import Store
from graspdata.format import GraspFile
from graspdata.geometry import params_to_corners
from graspdata.labels import label_maps
from graspdata.validate import validate_file


def test_between_puts_the_fingers_at_the_two_points():
    g = Grasp.between((10.0, 20.0), (30.0, 0.0), jaw=6.0)
    assert (g.cx, g.cy) == (20.0, 10.0)
    assert g.theta == pytest.approx(math.pi / 4, abs=1e-6)  # up-right on screen is counter-clockwise
    assert g.opening == pytest.approx(math.hypot(20, 20))
    corners = params_to_corners(np.array([g.params]))[0]
    fingers = sorted(map(tuple, np.round((corners[[0, 1]] + corners[[3, 2]]) / 2, 4)))
    assert fingers == [(10.0, 20.0), (30.0, 0.0)]


def test_theta_stays_below_pi_after_float32_rounding():
    g = Grasp.make(5, 5, math.pi - 1e-9, 10, 4)
    assert 0 <= np.float32(g.theta) < math.pi


def test_create_move_delete_undo_redo(grasp_file):
    model = Annotations(Store(grasp_file))
    before = model.state(2)
    assert before.grasps == ()
    created = model.apply(2, Create(Grasp.make(40, 30, 0.3, 20, 6)))
    uid = created.after.grasps[0].uid
    model.apply(2, Move(uid, 50, 35))
    assert model.state(2).grasps[0].params[:2] == (50.0, 35.0)
    model.apply(2, Delete(uid))
    assert model.state(2).grasps == ()
    assert model.history() == (3, 0)
    model.undo()
    assert model.state(2).grasps[0].params[:2] == (50.0, 35.0)
    model.undo()
    assert model.state(2).grasps[0].params[:2] == (40.0, 30.0)
    model.redo()
    assert model.state(2).grasps[0].params[:2] == (50.0, 35.0)
    assert model.history() == (2, 1)
    model.apply(2, Toggle(uid))  # a new edit drops the redo history
    assert model.history() == (3, 0)
    assert model.redo() is None
    assert model.state(2).grasps[0].positive is False
    assert model.state(2).grasps[0].score == 0.0
    while model.undo():
        pass
    assert model.state(2) == before


def test_commands_change_only_what_they_say(grasp_file):
    model = Annotations(Store(grasp_file))
    first = model.state(0).grasps[0]
    assert first.corners is not None  # source corners are kept while untouched
    model.apply(0, Rotate(first.uid, math.radians(200)))
    rotated = model.state(0).grasps[0]
    assert rotated.theta == pytest.approx(math.radians(20), abs=1e-6)
    assert (rotated.cx, rotated.opening, rotated.uid, rotated.corners) == (
        first.cx,
        first.opening,
        first.uid,
        None,
    )
    model.apply(0, Set(first.uid, opening=33, jaw=7))
    assert model.state(0).grasps[0].params[3:] == (33.0, 7.0)
    model.apply(0, Duplicate(first.uid))
    copy = model.state(0).grasps[-1]
    assert copy.uid != first.uid and copy.opening == 33.0
    assert math.hypot(copy.cx - first.cx, copy.cy - first.cy) == pytest.approx(7.0)
    n1 = len(model.state(1).grasps)
    model.apply(1, CopyFrom(model.state(0).grasps, "test/000"))
    assert len(model.state(1).grasps) == n1 + len(model.state(0).grasps)
    assert {g.instance for g in model.state(1).grasps[n1:]} == {-1}
    model.apply(3, Review(reviewed=True, flagged=True, note="blurry"))
    assert (model.state(3).reviewed, model.state(3).flagged, model.state(3).note) == (True, True, "blurry")
    assert model.progress() == (1, 5)


def test_undo_is_per_client_and_keeps_the_other_clients_edits(grasp_file):
    model = Annotations(Store(grasp_file))
    uid = model.state(0).grasps[0].uid
    model.apply(0, Move(uid, 10, 10), client="a")
    model.apply(1, Review(reviewed=True), client="b")
    assert model.undo("a").sample == 0  # a's undo does not touch b's edit
    assert model.state(1).reviewed
    n = len(model.state(2).grasps)
    mine = model.apply(2, Create(Grasp.make(10, 10, 0, 10, 4)), client="a").after.grasps[-1]
    theirs = model.apply(2, Create(Grasp.make(50, 50, 0, 10, 4)), client="b").after.grasps[-1]
    model.apply(2, Review(flagged=True), client="b")
    model.undo("a")
    assert [g.uid for g in model.state(2).grasps[n:]] == [theirs.uid] and model.state(2).flagged
    model.redo("a")
    assert [g.uid for g in model.state(2).grasps[n:]] == [mine.uid, theirs.uid]


def test_undo_refuses_when_another_client_changed_the_same_thing(grasp_file):
    model = Annotations(Store(grasp_file))
    uid = model.state(0).grasps[0].uid
    model.apply(0, Move(uid, 20, 20), client="a")
    model.apply(0, Toggle(uid), client="b")
    with pytest.raises(EditError, match="changed since by another client"):
        model.undo("a")
    assert model.state(0).grasps[0].params[:2] == (20.0, 20.0)
    model.apply(3, Review(note="one"), client="a")
    model.apply(3, Review(note="two"), client="b")
    with pytest.raises(EditError, match="note mark was changed"):
        model.undo("a")
    model.apply(4, Move(model.state(4).grasps[0].uid, 5, 5), client="a")
    model.apply(4, Delete(model.state(4).grasps[0].uid), client="b")
    with pytest.raises(EditError, match="deleted since"):
        model.undo("a")


def test_edit_of_a_deleted_rectangle_is_refused(grasp_file):
    model = Annotations(Store(grasp_file))
    uid = model.state(0).grasps[0].uid
    model.apply(0, Delete(uid))
    with pytest.raises(EditError, match="no longer exists"):
        model.apply(0, Move(uid, 1, 1))


def test_filters_follow_the_edits(grasp_file):
    model = Annotations(Store(grasp_file))
    assert model.matching("no grasps").tolist() == [2]
    assert model.matching("has negatives").tolist() == [0, 3]
    assert len(model.matching("not yet reviewed")) == 5
    model.apply(2, Create(Grasp.make(40, 30, 0.3, 20, 6, positive=False)))
    model.apply(4, Review(flagged=True))
    assert model.matching("no grasps").tolist() == []
    assert model.matching("has negatives").tolist() == [0, 2, 3]
    assert model.matching("flagged").tolist() == [4]


def test_concurrent_edits_are_serialised_and_none_is_lost(grasp_file):
    model = Annotations(Store(grasp_file))
    start = threading.Barrier(4)

    def edit(client: int) -> None:
        start.wait()
        for k in range(25):
            model.apply(2, Create(Grasp.make(10 + k, 10 + client, 0.1, 12, 4)), client=client)

    threads = [threading.Thread(target=edit, args=(c,)) for c in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(model.state(2).grasps) == 100
    assert len(model.snapshot().log) == 100


def test_save_and_reload_keep_edits_labels_review_and_log(grasp_file):
    session = Session(grasp_file)
    model = session.model
    untouched = GraspFile(grasp_file).grasps(4)
    g0 = model.state(0).grasps
    model.apply(0, Move(g0[0].uid, 61.5, 40.25), author="ann")
    model.apply(0, Delete(g0[2].uid), author="ann")
    model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)), author="bob")
    model.apply(3, Review(reviewed=True, note="checked"), author="bob")
    assert model.dirty
    report = session.save()
    assert report.samples == 3 and report.entries == 4
    assert not model.dirty
    assert validate_file(grasp_file) == []

    with GraspFile(grasp_file) as f:
        g = f.grasps(0)
        assert len(g) == 2
        assert g.params[0, :2].tolist() == [61.5, 40.25]
        np.testing.assert_allclose(g.corners[0], params_to_corners(g.params[:1])[0], atol=1e-4)
        assert tuple(g.corners[1].ravel().tolist()) == g0[1].corners  # untouched: source corners kept
        assert len(f.grasps(2)) == 1
        quality = f.read(2, ("quality",))["quality"]
        want = label_maps(f.grasps(2).params, f.grasps(2).positive, f.image_size, "full")[0]
        assert quality.any() and np.array_equal(quality, want)
        kept = f.grasps(4)
        assert np.array_equal(kept.corners, untouched.corners) and np.array_equal(
            kept.params, untouched.params
        )
        assert f.log() == ["test file: nothing dropped"]

    reloaded = Session(grasp_file)
    assert reloaded.model.state(0).grasps[0].params[:2] == (61.5, 40.25)
    assert reloaded.model.state(3).reviewed and reloaded.model.state(3).note == "checked"
    assert reloaded.model.progress() == (1, 5)
    log = reloaded.store.log()
    assert [(e.client, e.sample, e.sample_id) for e in log] == [
        ("ann", 0, "test/000"),
        ("ann", 0, "test/000"),
        ("bob", 2, "test/002"),
        ("bob", 3, "test/003"),
    ]
    assert log[0].action.startswith("move grasp 0 to (61.5, 40.2")

    reloaded.model.apply(1, Review(flagged=True), author="carol")
    reloaded.close()  # saves what is left
    assert [e.client for e in Store(grasp_file).log()] == ["ann", "ann", "bob", "bob", "carol"]
    assert validate_file(grasp_file) == []


def test_edits_made_during_a_save_stay_unsaved(grasp_file):
    session = Session(grasp_file)
    model = session.model
    model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)))
    snapshot = model.snapshot()
    model.apply(1, Review(reviewed=True))
    session.store.save(snapshot)
    model.saved(snapshot)
    assert model.dirty and model.snapshot().states.keys() == {1}
    assert len(model.snapshot().log) == 1


def test_autosave_writes_edits_without_being_asked(grasp_file):
    session = Session(grasp_file)
    saved = threading.Event()
    session.on_save(lambda report, error: report is not None and saved.set())
    session.start(autosave=0.05)
    session.model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)))
    assert saved.wait(30)
    session.close()
    assert len(GraspFile(grasp_file).grasps(2)) == 1
