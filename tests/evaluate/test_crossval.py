"""grasp-eval crossval: every fold trains every method on the other folds and scores it on its own; a shrunken
run over the genuine Cornell and Jacquard samples, and the refusals."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from evaluate.cascade import CascadeOptions
from evaluate.cli import main as eval_main
from evaluate.crossval import Plan, _sets_for, aggregate, plan_record
from graspdata.cli import main as data_main
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from train.data.sources import select

TINY = ["steps=2", "val_every=2", "checkpoint_every=2", "log_every=1", "workers=0", "val_limit=2",
        "detector.image_size=[120,160]", "detector.cpu_amp=false", "detector.channels_last=false",
        "ynet.fc_width=32", "ynet.crop_size=32", "qnet.crop_size=32", "grconvnet.crop_size=64",
        "grconvnet.channel_size=8", "batch_size=2"]  # fmt: skip


@pytest.fixture(scope="module")
def dev(realdata, tmp_path_factory):
    """The genuine samples, converted small, with a 2-fold image-wise split each."""
    out = tmp_path_factory.mktemp("crossval")
    files = []
    plate = ["--background", str(realdata / "cornell/backgrounds/pcdb0002r.png")]
    for kind, extra in (
        ("cornell", ["--size", "120", "160", *plate]),
        ("jacquard", ["--size", "128", "128"]),
    ):
        path = out / f"{kind}.h5"
        args = ["convert", kind, str(realdata / kind), "-o", str(path), "--quiet", *extra]
        assert data_main(args) == 0
        assert data_main(["split", str(path), "--kind", "image", "--folds", "2", "--seed", "0"]) == 0
        files.append(path)
    return out, files


@pytest.mark.slow
@pytest.mark.realdata
def test_a_shrunken_crossval_over_the_real_samples(dev, capsys):
    out, files = dev
    argv = ["crossval", "--data", *map(str, files), "--kind", "image", "--folds", "2", "--nets",
            "cascade,grconvnet", "--preset", "demo-cpu", "--device", "cpu", "--quiet", "-o", str(out / "cv"),
            "--set", *TINY]  # fmt: skip
    assert eval_main(argv) == 0
    table = capsys.readouterr().out
    summary = json.loads((out / "cv/crossval.json").read_text())
    methods = {(m["data"], m["method"]) for m in summary["methods"]}
    for f in files:
        for method in ("cascade", "grconvnet", "depth heuristic", "mask heuristic (true masks)",
                       "random grasp (true masks)"):  # fmt: skip
            assert (f.stem, method) in methods
            assert f"| {f.stem} | {method} |" in table
    for m in summary["methods"]:
        with GraspFile(out / f"{m['data']}.h5") as f:
            assert m["scored"] == len(f)  # every sample is tested exactly once, by the fold that holds it
        assert len(m["folds"]) == 2 and np.isclose(m["mean"], np.mean(m["folds"]))
    for fold in range(2):  # each run trained on the other fold only, and nothing chose its checkpoint
        record = yaml.safe_load((out / f"cv/fold{fold}/runs/qnet/config.yaml").read_text())["config"]
        assert record["split"] == f"image-2fold-seed0/fold{fold}"
        assert (record["val_fold"], record["keep_best"]) == (False, False)
        selection = select([str(f) for f in files], record["split"], val_fold=False)
        for f, train, test in zip(
            selection.files, selection.parts["train"], selection.parts["test"], strict=True
        ):
            assert not set(train) & set(test)
            assert set(train) | set(test) == set(range(len(f)))
    before = (out / "cv/crossval.json").read_text()

    # a score made with other cascade options (another default, or before they were recorded) is made again;
    # the peer's and the untouched cascade rows' are reused
    def score(fold, name):
        return out / f"cv/fold{fold}/eval/{files[0].stem}/{name}/score.json"

    stale = json.loads(score(0, "cascade").read_text())
    assert stale["cascade_options"] == asdict(CascadeOptions())
    assert json.loads(score(0, "grconvnet").read_text())["cascade_options"] is None
    other = {**stale, "correct": -1, "cascade_options": {**stale["cascade_options"], "proposals": 5}}
    score(0, "cascade").write_text(json.dumps(other))
    oracle = json.loads(score(1, "cascade--oracle-detector").read_text())
    unrecorded = {k: v for k, v in oracle.items() if k != "cascade_options"}
    score(1, "cascade--oracle-detector").write_text(json.dumps({**unrecorded, "correct": -1}))
    kept = {
        (f, n): score(f, n).stat().st_mtime_ns
        for f, n in ((0, "grconvnet"), (1, "grconvnet"), (1, "cascade"))
    }
    assert eval_main(argv) == 0  # a finished run resumes to the same figures without training again
    assert json.loads((out / "cv/crossval.json").read_text())["methods"] == json.loads(before)["methods"]
    assert json.loads(score(0, "cascade").read_text()) == stale
    assert json.loads(score(1, "cascade--oracle-detector").read_text()) == oracle
    assert all(score(f, n).stat().st_mtime_ns == t for (f, n), t in kept.items())


def test_a_missing_split_and_unknown_nets_are_refused(tmp_path, capsys):
    from tests.factories import make_file

    data = make_file(tmp_path / "d.h5")
    base = ["crossval", "--data", str(data), "--kind", "object", "--folds", "3", "--preset", "demo-cpu"]
    assert eval_main([*base, "-o", str(tmp_path / "cv")]) == 2
    assert "graspdata split" in capsys.readouterr().err
    assert eval_main([*base, "--nets", "cascade,resnet", "-o", str(tmp_path / "cv")]) == 2
    assert "resnet" in capsys.readouterr().err


def _freeze_bn(sets: list[str]) -> str | None:
    """The freeze_bn value a fold run gets (the last one set wins)."""
    values = [v.split("=", 1)[1] for v in sets if v.startswith("freeze_bn=")]
    return values[-1] if values else None


def test_fine_tuning_from_init_beside_extra_data_keeps_batchnorm_statistics_for_the_detector_and_the_peer():
    plan = Plan(data=[], kind="image", folds=3, seed=0, nets=("cascade", "grconvnet", "ggcnn2"),
                preset="real-cpu", init={"cascade": "sim", "grconvnet": "peer", "ggcnn2": "peer2"},
                extra=[Path("sim.h5")], sets={"grconvnet": ["freeze_bn=false"]})  # fmt: skip
    nets = ("detector", "ynet", "qnet", "grconvnet", "ggcnn2")
    want = {"detector": "true", "ynet": None, "qnet": None, "grconvnet": "false", "ggcnn2": None}
    assert {n: _freeze_bn(_sets_for(plan, n)) for n in nets} == want  # the user's set wins; GG-CNN2: no BN
    # recorded in plan.json, so a run of another rule does not resume
    assert plan_record(plan)["freeze_bn"] == ["detector", "grconvnet"]
    alone = Plan([], "image", 3, 0, ("cascade",), "real-cpu", init={"cascade": "sim"})  # one domain: moving
    assert _freeze_bn(_sets_for(alone, "detector")) is None and "freeze_bn" not in plan_record(alone)


def test_aggregate_gives_the_mean_the_sample_std_and_the_pooled_hits():
    rows = [{"data": "d", "method": "m", "fold": k, "correct": c, "scored": 4, "accuracy": c / 4}
            for k, c in enumerate((1, 3))]  # fmt: skip
    (m,) = aggregate(rows)
    assert m["mean"] == 0.5 and m["std"] == pytest.approx(np.std([0.25, 0.75], ddof=1))
    assert (m["correct"], m["scored"]) == (4, 8) and 0 < m["ci"][0] < 0.5 < m["ci"][1] < 1


def test_selection_folds_stay_out_of_the_mean_and_the_pooled_hits():
    rows = [{"data": "d", "method": "m", "fold": k, "correct": c, "scored": 4, "accuracy": c / 4}
            for k, c in enumerate((4, 1, 3))]  # fmt: skip
    (m,) = aggregate(rows, selection=(0,))
    assert m["folds"] == [0.25, 0.75] and m["mean"] == 0.5 and (m["correct"], m["scored"]) == (4, 8)
    assert m["selection"] == {0: 1.0}


def test_leaks_and_changed_plans_are_refused_before_any_training(tiny, tmp_path, capsys):
    from graspdata.splits import SplitSpec, add_splits

    data = tmp_path / "d.h5"
    data.write_bytes(tiny.data.read_bytes())
    add_splits(data, [SplitSpec(kind="image", folds=2, seed=0)])
    base = ["crossval", "--data", str(data), "--kind", "image", "--folds", "2", "--preset", "demo-cpu",
            "--nets", "cascade", "--quiet"]  # fmt: skip
    cases = [
        (["--extra-data", str(tiny.data)], "--extra-data holds samples of"),
        (
            [f"--compare=old={tiny.bundle}"],
            "this bundle trained on samples of",
        ),  # the tiny bundle saw these ids
        ([f"--init=cascade={tiny.bundle}"], "this bundle trained on samples of"),
        ([f"--compare=cascade={tiny.peer}"], "the name is another row's"),
    ]
    for extra, message in cases:
        assert eval_main([*base, *extra, "-o", str(tmp_path / "cv")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "cv").exists()
    (tmp_path / "cv").mkdir()
    (tmp_path / "cv" / "plan.json").write_text(
        json.dumps({"split": "image-2fold-seed0", "preset": "paper", "configs": {}})
    )
    assert eval_main([*base, "-o", str(tmp_path / "cv")]) == 2
    assert "another plan (" in capsys.readouterr().err


def test_two_folds_train_only_without_a_validation_fold(tmp_path):
    """Crossval's val_fold=false needs no third fold: the other fold trains, this one tests."""
    from tests.train.test_overlap import _write

    path = _write(tmp_path / "f.h5", [f"x/{k}" for k in range(4)], split={"fold0": [0, 1], "fold1": [2, 3]})
    with pytest.raises(GraspDataError, match=">= 3 folds"):
        select([str(path)], "s/fold0")
    parts = select([str(path)], "s/fold1", val_fold=False).parts
    assert parts["train"][0].tolist() == [0, 1] and parts["test"][0].tolist() == [2, 3]


def test_an_interrupted_fold_run_resumes_from_its_checkpoint_and_one_without_is_refused(tmp_path):
    from evaluate import crossval

    plan = crossval.Plan(
        [tmp_path / "x.h5"], kind="image", folds=5, seed=0, nets=("grconvnet",), preset="real-cpu"
    )
    root = tmp_path / "fold1"
    run = root / "runs" / "grconvnet"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.pt").write_bytes(b"")
    assert crossval.fold_runs(plan, 1, root, 1) == [("grconvnet", ["grconvnet", "--resume", str(run)])]
    (run / "summary.json").write_text(json.dumps({"step": 300, "steps": 300, "val_pending": True}))
    resumed = [("grconvnet", ["grconvnet", "--resume", str(run)])]
    assert crossval.fold_runs(plan, 1, root, 1) == resumed  # a Ctrl-C at its last step put off the validation
    (run / "summary.json").write_text(json.dumps({"step": 300, "steps": 300, "val_pending": False}))
    assert crossval.fold_runs(plan, 1, root, 1) == []  # finished
    (run / "summary.json").write_text("{")
    with pytest.raises(GraspDataError, match="unreadable run summary"):
        crossval.fold_runs(plan, 1, root, 1)
    (run / "summary.json").unlink()
    (run / "checkpoints" / "last.pt").unlink()
    with pytest.raises(GraspDataError, match="without a checkpoint"):
        crossval.fold_runs(plan, 1, root, 1)


def test_every_folds_runs_go_into_lanes_fold_by_fold_longest_first_with_the_lanes_share_of_the_cores(
    tmp_path, monkeypatch
):
    from evaluate import crossval, schedule

    plan = crossval.Plan([tmp_path / "x.h5"], "image", 3, 0, ("cascade", "grconvnet"), "real-cpu",
                         sets={"qnet": ["threads=4"]})  # fmt: skip
    jobs = crossval.training_jobs(plan, tmp_path, threads=1)
    schedule.check(jobs)
    assert [j.name for j in jobs] == [
        f"fold{k}-{n}" for k in range(3) for n in ("grconvnet", "qnet", "detector", "ynet")
    ]
    for job in jobs:
        fold = job.name.split("-")[0]
        assert f"image-3fold-seed0/{fold}" in job.args and str(tmp_path / fold / "runs") in " ".join(job.args)
        sets = list(job.args[job.args.index("--set") + 1 :])
        assert sets[0] == "threads=1" and ("threads=4" in sets) == job.name.endswith(
            "qnet"
        )  # the user's wins
    seen = []

    class Recorder:  # Lanes, recording how many, the threads each job gets and the failure rule
        def __init__(self, steps, lanes, logs, echo, drain=False, finished=None):
            self.lanes, self.logs, self.drain = lanes, logs, drain

        def run(self, jobs):
            seen.append(
                (
                    self.lanes,
                    self.logs,
                    self.drain,
                    {a for j in jobs for a in j.args if a.startswith("threads=")},
                )
            )

    monkeypatch.setattr(crossval, "Lanes", Recorder)
    run = []
    monkeypatch.setattr(crossval, "_run", lambda steps, module, args, quiet: run.append(args[0]))
    for cores in (4, 1):  # one core: one lane, the runs one after another with their output here
        monkeypatch.setattr(schedule, "cores", lambda n=cores: n)
        crossval.train_folds(replace(plan, lanes=2, quiet=True), tmp_path, steps=None)
    assert seen == [(2, tmp_path / "logs", True, {"threads=2", "threads=4"})]
    assert run == [j.args[0] for j in jobs]


def _finished_run(root: Path, net: str) -> None:
    run = root / "runs" / net
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"step": 2, "steps": 2}))


def _in_order(ended: list) -> type:
    """A stand-in for Lanes that ends the jobs in list order, appending each name to `ended`."""

    class InOrder:
        def __init__(self, steps, lanes, logs, echo, drain=False, finished=None):
            self.finished = finished

        def run(self, jobs):
            for job in jobs:
                ended.append(job.name)
                self.finished(job)

    return InOrder


@pytest.mark.parametrize("lanes", [1, 2])
def test_each_fold_is_handed_on_for_scoring_as_soon_as_its_runs_are_trained_a_trained_one_at_once(
    tmp_path, monkeypatch, lanes
):
    """Fold 0 was trained before (a resumed crossval): scored before any run starts. Folds 1 and 2: each
    scored right after its last run. Every fold with the lanes' share of the cores as torch threads."""
    import torch

    from evaluate import crossval, schedule

    plan = crossval.Plan([tmp_path / "x.h5"], "image", 3, 0, ("grconvnet", "ggcnn2"), "real-cpu", lanes=lanes,
                         quiet=True)  # fmt: skip
    for net in ("grconvnet", "ggcnn2"):
        _finished_run(tmp_path / "fold0", net)
    monkeypatch.setattr(schedule, "cores", lambda: 2)
    events = []
    monkeypatch.setattr(crossval, "Lanes", _in_order(events))
    monkeypatch.setattr(crossval, "_run", lambda steps, module, args, quiet: events.append(
        next(f"{f}-{args[0]}" for f in ("fold0", "fold1", "fold2") if f in " ".join(args))))  # fmt: skip
    threads = torch.get_num_threads()
    crossval.train_folds(plan, tmp_path, None, lambda fold: events.append((fold, torch.get_num_threads())))
    share = 1 if lanes == 2 else 2  # two lanes on 2 cores: one thread each
    assert events == [(0, share), "fold1-ggcnn2", "fold1-grconvnet", (1, share),
                      "fold2-ggcnn2", "fold2-grconvnet", (2, share)]  # fmt: skip
    assert torch.get_num_threads() == threads


def test_a_fold_whose_scoring_fails_leaves_the_training_going_and_the_error_comes_at_the_end(
    tmp_path, monkeypatch, capsys
):
    from evaluate import crossval, schedule

    plan = crossval.Plan([tmp_path / "x.h5"], "image", 3, 0, ("grconvnet",), "real-cpu", lanes=2)
    monkeypatch.setattr(schedule, "cores", lambda: 2)
    trained, scored = [], []

    def score(fold):
        if fold == 0:
            raise GraspDataError("no split part x/fold0", tmp_path / "x.h5")
        scored.append(fold)

    monkeypatch.setattr(crossval, "Lanes", _in_order(trained))
    with pytest.raises(GraspDataError, match="no split part x/fold0"):
        crossval.train_folds(plan, tmp_path, None, score)
    assert trained == ["fold0-grconvnet", "fold1-grconvnet", "fold2-grconvnet"] and scored == [1, 2]
    assert "fold 1 not scored" in capsys.readouterr().out


def test_a_failed_run_is_one_line_naming_its_command_and_log_and_a_bad_fold_refuses_before_any_training(
    tmp_path, monkeypatch
):
    from evaluate import crossval, schedule

    plan = crossval.Plan([tmp_path / "x.h5"], "image", 3, 0, ("grconvnet",), "real-cpu", lanes=2)
    monkeypatch.setattr(schedule, "cores", lambda: 2)
    job = crossval.training_jobs(plan, tmp_path, 1)[1]

    def fails(self, jobs):
        raise schedule.JobFailed(job, 3, tmp_path / "logs" / "fold1-grconvnet.log")

    monkeypatch.setattr(crossval.Lanes, "run", fails)
    with pytest.raises(
        GraspDataError,
        match=r"step failed \(exit 3\): grasp-train grconvnet .*fold1.*; its output: .*fold1-grconvnet.log",
    ):
        crossval.train_folds(plan, tmp_path, crossval.Steps())
    (tmp_path / "fold2" / "runs" / "grconvnet").mkdir(parents=True)  # no checkpoint
    monkeypatch.setattr(crossval.Lanes, "run", lambda self, jobs: pytest.fail("trained"))
    with pytest.raises(GraspDataError, match="without a checkpoint"):
        crossval.train_folds(plan, tmp_path, crossval.Steps())


def test_a_config_that_changed_since_the_plan_was_written_is_refused(tmp_path, monkeypatch):
    from evaluate import crossval as cv

    plan = Plan([tmp_path / "d.h5"], "image", 2, 0, ("cascade", "grconvnet"), "demo-cpu")
    out = tmp_path / "cv"
    cv.claim(plan, out)
    recorded = json.loads((out / "plan.json").read_text())["configs"]
    assert set(recorded) == {"detector", "ynet", "qnet", "grconvnet"}
    assert recorded["detector"]["backbone_width"] == 32
    assert recorded["grconvnet"]["zoom_min"] == 0.5  # a default of the code, which the preset does not set
    cv.claim(plan, out)  # the same preset: the run resumes
    edited = cv.load_preset("demo-cpu")
    edited["detector"]["backbone_width"] = 64
    monkeypatch.setattr(cv, "load_preset", lambda name: edited)
    with pytest.raises(GraspDataError, match=r"another plan \(configs differ\)"):
        cv.claim(plan, out)
    old = {k: v for k, v in json.loads((out / "plan.json").read_text()).items() if k != "configs"}
    (out / "plan.json").write_text(json.dumps(old))
    with pytest.raises(GraspDataError, match="predates the record of its networks' configs"):
        cv.claim(plan, out)


def test_a_resume_whose_lanes_would_give_its_runs_other_threads_is_refused(tmp_path, monkeypatch):
    from evaluate import crossval as cv
    from evaluate import schedule

    monkeypatch.setattr(schedule, "cores", lambda: 2)
    plan = Plan([tmp_path / "d.h5"], "image", 2, 0, ("grconvnet",), "demo-cpu", lanes=2)
    cv.claim(plan, tmp_path / "cv")
    assert json.loads((tmp_path / "cv" / "plan.json").read_text())["threads"] == 1
    cv.claim(plan, tmp_path / "cv")
    with pytest.raises(
        GraspDataError, match=r"train with 1 torch threads each, not 2 \(--lanes 1 on 2 cores\)"
    ):
        cv.claim(replace(plan, lanes=1), tmp_path / "cv")
    monkeypatch.setattr(schedule, "cores", lambda: 4)  # another machine: --lanes 4 gives the same threads
    cv.claim(replace(plan, lanes=4), tmp_path / "cv")


def test_a_scored_folds_hits_print_one_aligned_line_a_method():
    from evaluate.crossval import fold_lines

    rows = [{"data": "real-cornell", "method": "cascade", "correct": 3, "scored": 4},
            {"data": "real-jacquard", "method": "depth heuristic", "correct": 2, "scored": 4}]  # fmt: skip
    lines = fold_lines(rows).splitlines()
    assert [line.split() for line in lines] == [["real-cornell", "cascade", "3/4"],
                                                ["real-jacquard", "depth", "heuristic", "2/4"]]  # fmt: skip
    assert len({line.rindex(" ") for line in lines}) == 1  # the hits in one column


def test_every_fold_runs_warning_is_printed_kept_in_the_json_and_listed_under_the_table(
    tmp_path, monkeypatch, capsys
):
    from evaluate import crossval

    plan = crossval.Plan([tmp_path / "x.h5"], "image", 3, 0, ("cascade", "grconvnet"), "real-cpu", quiet=True)
    said = {
        0: "its quality map barely depends on its input",
        2: "its quality map barely depends on it, again",
    }
    for fold in range(3):
        (tmp_path / f"fold{fold}" / "runs" / "grconvnet").mkdir(parents=True)
        (tmp_path / f"fold{fold}" / "runs" / "grconvnet" / "summary.json").write_text(
            json.dumps({"warning": said.get(fold)})
        )  # qnet and the others have no summary: no warning
    for name in ("check_split", "check_names", "check_sources", "claim"):
        monkeypatch.setattr(crossval, name, lambda *args: None)
    monkeypatch.setattr(crossval, "train_folds", lambda plan, out, steps, score: [score(f) for f in range(3)])
    monkeypatch.setattr(crossval, "bundle_fold", lambda *args: {})
    row = {"data": "d", "method": "grconvnet", "correct": 0, "scored": 4, "accuracy": 0.0}
    monkeypatch.setattr(crossval, "score_fold", lambda plan, fold, root, bundles: [{**row, "fold": fold}])
    summary = crossval.crossval(plan, tmp_path)
    assert summary["warnings"] == {f"fold{f}": {"grconvnet": text} for f, text in said.items()}
    assert json.loads((tmp_path / "crossval.json").read_text())["warnings"] == summary["warnings"]
    out = capsys.readouterr().out
    assert all(f"[crossval] fold{f} grconvnet: warning: {text}" in out for f, text in said.items())
    assert (tmp_path / "crossval.md").read_text().endswith(f"- fold2 grconvnet: {said[2]}\n")


def test_a_run_warning_reads_from_its_summary_and_the_table_leaves_out_an_empty_list(tmp_path):
    from evaluate.crossval import markdown, run_warnings

    plan = Plan([tmp_path / "x.h5"], "image", 2, 0, ("cascade", "grconvnet"), "real-cpu")
    for net, warning in (("grconvnet", "its quality map barely depends on its input"), ("qnet", None)):
        (tmp_path / "runs" / net).mkdir(parents=True)
        (tmp_path / "runs" / net / "summary.json").write_text(json.dumps({"warning": warning}))
    assert run_warnings(plan, tmp_path) == {"grconvnet": "its quality map barely depends on its input"}
    assert "warning" not in markdown({"split": "s", "preset": "p", "methods": [], "warnings": {}})
