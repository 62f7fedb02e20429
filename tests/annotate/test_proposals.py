"""Proposals without a model: uncertainty and the review order, the cache file, labels made from proposals and
their accounting in the edit log."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from annotate.model import Create, Delete, Duplicate, EditError, FromProposal, Grasp, Move
from annotate.panels.browse import by_uncertainty
from annotate.proposals import MAX_UNCERTAINTY, Proposals, uncertainty
from annotate.proposer import ProposalCache, ProposalService, cache_path
from annotate.session import Session
from annotate.store import Store
from graspdata.errors import GraspDataError
from graspdata.info import file_info, format_info
from graspdata.provenance import handled, label_origins

MODEL = "ab" * 32
KEY = "12" * 32


def record(
    i: int, scores, clear=None, candidates=None, model: str = MODEL, key: str = KEY, content=""
) -> dict:
    grasps = [[40.0 + 5 * k, 30.0, 0.5, 20.0, 8.0, s] for k, s in enumerate(scores)]
    return {"sample": i, "id": f"test/{i:03d}", "model": model, "grasps": grasps,
            "clear": clear or [True] * len(scores), "objects": 1, "candidates": candidates or [], "key": key,
            "content": content}  # fmt: skip


def test_uncertainty_terms():
    sure = Proposals.from_record(record(0, [0.9]))
    assert uncertainty(sure) == pytest.approx(0.1)
    nothing = Proposals.from_record(record(1, []))
    assert uncertainty(nothing) == MAX_UNCERTAINTY
    collides = Proposals.from_record(record(2, [0.9, 0.8], clear=[False, True]) | {"objects": 2})
    assert uncertainty(collides) == pytest.approx(0.1 + 0.5)
    alternative = Proposals.from_record(
        record(2, [0.9, 0.8], clear=[True, False])
    )  # one object's alternative
    assert uncertainty(alternative) == pytest.approx(0.1)
    # Two candidates of one object, nearly as strong, 90 degrees apart: full disagreement times 0.8 / 1.0.
    torn = [[1.0, 50, 50, 0.0, 20], [0.8, 50, 50, math.pi / 2, 20]]
    assert uncertainty(Proposals.from_record(record(3, [0.9], candidates=[torn]))) == pytest.approx(0.1 + 0.8)
    # The same grasp twice is no disagreement.
    same = [[1.0, 50, 50, 0.0, 20], [0.9, 51, 50, 0.01, 20]]
    assert uncertainty(Proposals.from_record(record(4, [0.9], candidates=[same]))) < 0.2


def test_review_order_puts_the_most_uncertain_first_and_the_uncomputed_last():
    unreviewed = np.array([0, 2, 3, 5, 7])
    known = {0: 0.2, 3: 1.5, 5: 0.2, 6: 9.0}  # 6 is reviewed: not in the order
    assert by_uncertainty(unreviewed, known).tolist() == [3, 0, 5, 2, 7]


def test_malformed_records_are_refused():
    with pytest.raises(ValueError, match="malformed"):
        Proposals.from_record({"id": "x", "model": MODEL, "grasps": [[1, 2, 3]]})


def test_cache_file_keeps_proposals_per_model_and_sample_id(tmp_path):
    path = cache_path(tmp_path / "set.h5")
    assert path.name == "set.h5.proposals.jsonl"
    ids = ["test/000", "test/001", "test/002"]
    cache = ProposalCache(KEY, ids, path)
    cache.put(1, Proposals.from_record(record(1, [0.7, 0.6])))
    cache.put(2, Proposals.from_record(record(2, [0.4])))
    with path.open("a") as f:
        f.write(json.dumps(record(0, [0.9], key="cd" * 32)) + "\n")  # another model's or options'
        f.write('{"sample": 0, "id": "test/000", "mod')  # a torn last line
    again = ProposalCache(KEY, ["test/002", "test/001", "test/000"], path)  # the samples reordered
    assert again.get(0).grasps[0].score == pytest.approx(0.4)  # found by sample id, not index
    assert again.get(1).grasps[0].score == pytest.approx(0.7)
    assert 2 not in again  # only another model's proposals, and a torn line
    assert set(again.uncertainties()) == {0, 1}
    memory = ProposalCache(KEY, ids, None)
    memory.put(0, Proposals.from_record(record(0, [0.5])))
    assert memory.get(0) is not None and not (tmp_path / "none").exists()


def test_log_accounting_is_net_of_undo_and_redo():
    actions = [
        f"accept proposal 1 of model {MODEL}: create positive grasp 3 at (1.0, 2.0) theta 3.0 deg",
        f"reject proposal 2 of model {MODEL}: create negative grasp 4 at (1.0, 2.0) theta 3.0 deg",
        f"edit proposal 3 of model {MODEL}: create positive grasp 5 at (1.0, 2.0) theta 3.0 deg",
        "move grasp 5 to (3.0, 4.0)",
        "create positive grasp 6 at (1.0, 2.0) theta 3.0 deg opening 20.0 jaw 8.0",
        f"undo: reject proposal 2 of model {MODEL}: create negative grasp 4 at (1.0, 2.0) theta 3.0 deg",
        "create negative grasp 6 at (1.0, 2.0) theta 3.0 deg opening 20.0 jaw 8.0",
        "undo: create negative grasp 6 at (1.0, 2.0) theta 3.0 deg opening 20.0 jaw 8.0",
        "redo: create negative grasp 6 at (1.0, 2.0) theta 3.0 deg opening 20.0 jaw 8.0",
        "mark reviewed",
    ]
    counts = label_origins({0: actions}, {0: 7})  # 3 labels from the file, 4 made here
    assert counts == {"accepted": 1, "edited": 1, "rejected": 0, "by_hand": 2, "models": [MODEL]}
    assert handled(actions, 7) == {(MODEL, 1), (MODEL, 3)}


def test_origins_follow_the_labels_through_delete_duplicate_move_and_undo(grasp_file):
    params = (41.25, 33.5, 2.9670596, 44.463482, 12.049603)
    session = Session(grasp_file)
    model = session.model

    def made(i: int, verb: str, rank: int) -> int:
        model.apply(i, FromProposal.make(params, verb, rank, MODEL))
        return model.state(i).grasps[-1].uid

    first = made(0, "accept", 1)  # the referee's replay: accept, duplicate, delete the original
    model.apply(0, Duplicate(first))
    model.apply(0, Delete(first))
    assert handled(model.unsaved_actions(0), len(model.state(0).grasps)) == set()  # proposal 1 is open again
    moved = made(1, "accept", 2)  # accepted with G, then moved: edited
    model.apply(1, Move(moved, 50.0, 40.0))
    made(2, "edit", 3)  # opened with O, left as it was: the proposal's values, accepted
    kept = made(3, "accept", 1)  # deleted, then the delete undone: accepted again
    model.apply(3, Delete(kept))
    model.undo()
    model.apply(4, Create(Grasp.make(*params)))  # by hand, undone and redone
    model.undo()
    model.redo()
    assert handled(model.unsaved_actions(3), len(model.state(3).grasps)) == {(MODEL, 1)}
    session.save()
    session.close(save=False)
    origins = file_info(grasp_file)["label_origins"]
    assert origins == {"accepted": 2, "edited": 1, "rejected": 0, "by_hand": 2, "models": [MODEL]}


def test_an_accepted_proposal_is_stored_as_a_typed_rectangle_and_counted(grasp_file, tmp_path):
    params = (41.25, 33.5, 2.9670596, 44.463482, 12.049603)
    session = Session(grasp_file)
    model = session.model
    model.apply(0, FromProposal.make(params, "accept", 1, MODEL), "k", "alice")
    model.apply(1, Create(Grasp.make(*params)), "k", "alice")
    model.apply(1, FromProposal.make(params, "reject", 2, MODEL), "k", "alice")
    assert model.state(1).grasps[-1].positive is False and model.state(1).grasps[-1].score == 0.0
    assert handled(model.unsaved_actions(1), len(model.state(1).grasps)) == {(MODEL, 2)}
    session.save()
    session.close(save=False)
    with h5py.File(grasp_file) as f:
        offsets = f["grasps/offsets"][:]
        rows = {name: f[f"grasps/{name}"][:] for name in ("params", "corners", "positive", "instance", "score",
                                                          "angle_bin")}  # fmt: skip
    accepted, typed = offsets[1] - 1, offsets[2] - 2
    for name, values in rows.items():
        assert values[accepted].tobytes() == values[typed].tobytes(), name
    log = Store(grasp_file).log()
    assert log[0].action.startswith(f"accept proposal 1 of model {MODEL}: create positive grasp")
    info = file_info(grasp_file)
    assert info["label_origins"] == {
        "accepted": 1,
        "edited": 0,
        "rejected": 1,
        "by_hand": 1,
        "models": [MODEL],
    }
    assert "1 accepted proposals, 0 edited proposals, 1 by hand" in format_info(info)


def test_files_without_an_edit_log_report_no_origins(grasp_file):
    assert file_info(grasp_file)["label_origins"] is None
    assert "labels made in the annotator" not in format_info(file_info(grasp_file))


def test_a_proposal_verb_must_be_known():
    with pytest.raises(EditError):
        FromProposal.make((1, 2, 3, 4, 5), "approve", 1, MODEL)


def test_a_bad_model_is_one_line_and_exit_2(grasp_file, tmp_path, capsys):
    from annotate.cli import main

    assert main([str(grasp_file), "--port", "0", "--model", str(tmp_path / "missing")]) == 2
    assert "no such bundle directory" in capsys.readouterr().err
    assert main([str(grasp_file), "--port", "0", "--model", str(tmp_path)]) == 2  # a folder, not a bundle
    err = capsys.readouterr().err.strip()
    assert "the proposer did not start" in err and "not a model bundle" in err and len(err.splitlines()) == 1


def test_the_reviewed_samples_become_a_split_for_training(grasp_file, capsys):
    from annotate.model import Review
    from graspdata.cli import main
    from graspdata.format import GraspFile
    from graspdata.validate import validate_file

    assert main(["split", str(grasp_file), "--reviewed"]) == 2  # not reviewed in the annotator yet
    assert "no review marks" in capsys.readouterr().err
    session = Session(grasp_file)
    for i in (1, 3):
        session.model.apply(i, Review(reviewed=True))
    session.close()
    assert main(["split", str(grasp_file), "--reviewed"]) == 0
    with GraspFile(grasp_file) as f:
        parts = f.splits()["reviewed"]
    assert parts["train"].tolist() == [1, 3] and parts["test"].tolist() == [0, 2, 4]
    assert validate_file(grasp_file) == []
    for options in (["--seed", "1"], ["--kind", "object"], ["--name", "mine"]):
        assert main(["split", str(grasp_file), "--reviewed", *options]) == 2  # refused, not ignored
        err = capsys.readouterr().err.strip()
        assert f"--reviewed takes no {options[0]}" in err and len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as exit_:
        main(["split", str(grasp_file), "--reviewed", "--folds", "3"])
    assert exit_.value.code == 2
    capsys.readouterr()
    session = Session(grasp_file)
    for i in range(5):
        session.model.apply(i, Review(reviewed=True))
    session.close()
    assert main(["split", str(grasp_file), "--reviewed"]) == 2  # every sample reviewed: no test part
    assert "every sample is reviewed" in capsys.readouterr().err
    session = Session(grasp_file)
    for i in range(5):
        session.model.apply(i, Review(reviewed=False))
    session.close()
    assert main(["split", str(grasp_file), "--reviewed"]) == 2
    assert "no sample is reviewed" in capsys.readouterr().err


def test_cached_proposals_of_a_reconverted_file_are_stale(make_file, tmp_path):
    path = make_file(tmp_path / "set.h5")
    store = Store(path)
    ids, made_on = store.ids, [store.digest(i) for i in range(len(store))]
    store.close()
    cache = ProposalCache(KEY, ids, cache_path(path))
    for i in range(2):
        cache.put(i, Proposals.from_record(record(i, [0.8], content=made_on[i]) | {"id": ids[i]}))
    store = Store(path)
    assert ProposalCache(KEY, ids, cache_path(path), store.digest).get(0) is not None  # the same file
    store.close()
    make_file(path, size=(40, 56))  # converted again: the same ids, another size and content
    store = Store(path)
    assert store.ids == ids and store.digest(0) != made_on[0]
    again = ProposalCache(KEY, ids, cache_path(path), store.digest)
    assert again.get(0) is None and 1 not in again and again.uncertainties() == {}
    store.close()


def test_readonly_reads_the_cache_and_never_appends(tmp_path):
    path = cache_path(tmp_path / "set.h5")
    ProposalCache(KEY, ["test/000", "test/001"], path).put(0, Proposals.from_record(record(0, [0.8])))
    before = path.read_bytes()
    readonly = ProposalCache(KEY, ["test/000", "test/001"], path, append=False)
    assert readonly.get(0) is not None
    readonly.put(1, Proposals.from_record(record(1, [0.5])))
    assert readonly.get(1) is not None and path.read_bytes() == before


def fake_proposer(body: str) -> list[str]:
    """A proposer process: its header, then `body` (Python, reading requests from stdin)."""
    head = json.dumps({"model": MODEL, "key": KEY})
    return [sys.executable, "-c", f"import json, sys\nprint({head!r}, flush=True)\n{body}"]


def service(grasp_file, body: str) -> ProposalService:
    ids = Store(grasp_file).ids
    return ProposalService(grasp_file, grasp_file, ids, cache=False, command=fake_proposer(body))


def test_a_dead_proposer_is_reported_not_computing_forever(grasp_file):
    body = "sys.stdin.readline()\nprint('Traceback ...', file=sys.stderr)\nprint('RuntimeError: boom', file=sys.stderr)\nsys.exit(3)"
    proposer = service(grasp_file, body)
    told: list[int] = []
    proposer.on_ready(told.append)
    proposer.want(0)
    deadline = time.monotonic() + 20
    while proposer.stopped is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proposer.stopped == "proposer stopped: exit 3, RuntimeError: boom"
    assert proposer.error(0) == proposer.stopped and proposer.pending() == 0 and 0 in told
    proposer.close()


def test_errors_and_replies_for_another_sample_are_recorded_and_dropped(grasp_file):
    ids = Store(grasp_file).ids
    good = record(2, [0.8]) | {"id": ids[2]}
    body = (
        "for line in sys.stdin:\n"
        "    i = int(line)\n"
        f"    ids = {ids!r}\n"
        "    reply = {'sample': i, 'id': ids[i], 'error': 'ValueError: no depth'} if i == 0 else "
        f"{{'sample': 0, 'id': ids[0]}} if i == 1 else {good!r}\n"
        "    print(json.dumps(reply), flush=True)"
    )
    proposer = service(grasp_file, body)
    for i in (2, 1, 0):
        proposer.want(i)
    deadline = time.monotonic() + 20
    while len(proposer.errors) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proposer.errors[0] == "ValueError: no depth"
    assert "a reply for sample 0" in proposer.errors[1] and proposer.get(1) is None
    assert proposer.get(2) is not None and proposer.error(2) is None
    proposer.close()


def test_a_proposer_that_fails_to_start_is_one_line_with_its_last_stderr_line(grasp_file):
    command = [
        sys.executable,
        "-c",
        "import sys; print('loading', file=sys.stderr); sys.exit('fatal: no GPU')",
    ]
    with pytest.raises(GraspDataError) as error:
        ProposalService(grasp_file, grasp_file, Store(grasp_file).ids, cache=False, command=command)
    assert "the proposer did not start (fatal: no GPU)" in str(error.value)
    assert len(str(error.value).splitlines()) == 1


def test_a_failure_after_the_start_kills_the_proposer(grasp_file, monkeypatch):
    started: list[subprocess.Popen] = []
    real = subprocess.Popen
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: started.append(real(*a, **k)) or started[-1])

    def broken(*args, **kwargs):
        raise RuntimeError("cache unreadable")

    monkeypatch.setattr("annotate.proposer.ProposalCache", broken)
    with pytest.raises(GraspDataError, match="RuntimeError: cache unreadable"):
        service(grasp_file, "sys.stdin.read()")
    assert started[0].poll() is not None  # killed and reaped
