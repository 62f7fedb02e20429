"""`python -m evaluate.demo`: its steps, and it never deletes a folder that is not a previous demo's output."""

from __future__ import annotations

import pytest

from evaluate import demo


def test_a_folder_with_other_files_is_refused_and_kept(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    (tmp_path / "report").mkdir()
    with pytest.raises(SystemExit, match=r"thesis\.tex"):
        demo.main(["-o", str(tmp_path)])
    assert (tmp_path / "thesis.tex").read_text() == "years of work"


def test_a_previous_demo_is_cleared(tmp_path):
    out = tmp_path / "demo"
    (out / "runs").mkdir(parents=True)
    (out / "data" / "train.h5").parent.mkdir()
    (out / "data" / "train.h5").write_text("")
    demo.clear(out)
    assert not out.exists()
    demo.clear(out)  # nothing there: nothing to do


def test_the_demo_trains_each_network_for_its_presets_steps_or_its_tunes():
    assert demo.planned_steps(demo.Plan()) == {
        "detector": (600, 100),  # demo-cpu's; TUNES' (real-cpu: 600)
        "ynet": (200, 100),
        "qnet": (150, 150),
        "ggcnn2": (400, 200),
    }
    assert demo.planned_steps(demo.QUICK) == dict.fromkeys(("detector", "ynet", "qnet", "ggcnn2"), (4, 4))


def test_the_demos_test_scenes_take_seeds_no_decision_has_looked_at():
    seen = {
        0,
        1,
        2,
        3,
        1002,
        1004,
        1012,
        1014,
    }  # capture seeds of test objects (docs/sim-eval.md, "Seeds and folds")
    test = {demo.CAPTURE_SEEDS["held-out"], demo.CAPTURE_SEEDS["detector-test"]}
    assert test.isdisjoint(seen) and len(test) == 2


def test_every_conversion_step_comes_after_the_steps_that_write_its_files(tmp_path):
    from evaluate.schedule import check

    jobs = demo.conversion_jobs(demo.Demo(tmp_path, demo.QUICK))
    check(jobs)  # unique names, and each job after earlier ones only
    by_name = {job.name: job for job in jobs}

    def before(job):  # the jobs that have finished whenever `job` starts
        return set(job.after).union(*(before(by_name[name]) for name in job.after))

    writer = {}  # data file -> the job that wrote it last (a split rewrites the file it splits)
    for job in jobs:
        args = list(job.args)
        out = args[args.index("-o") + 1] if "-o" in args else None
        for path in (a for a in args if a.startswith(str(tmp_path / "data")) and a != out):
            assert writer.get(path) in before(job), f"{job.name} reads {path} before it is written"
            if args[0] == "split":
                writer[path] = job.name
        if out:
            writer[out] = job.name
    assert {"expand", "validate-train-ynet-1deg", "validate-held-out", "split-real-jacquard"} <= set(by_name)
