"""`python -m evaluate.demo`: its plans, and it never deletes a folder that is not a previous demo's output."""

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


def test_make_demo_trains_every_network_the_peer_alike_on_a_share_of_the_full_plans_steps():
    short, full = demo.planned_steps(demo.Plan()), demo.planned_steps(demo.FULL)
    assert full == {"detector": (600, 100), "ynet": (200, 100), "qnet": (150, 150), "grconvnet": (100, 100)}
    shares = {n: [s / f for s, f in zip(short[n], full[n], strict=True)] for n in full}
    assert all(0.5 <= x < 1 for pair in shares.values() for x in pair)
    cascade = [x for n in ("detector", "ynet", "qnet") for x in shares[n]]
    assert min(shares["grconvnet"]) >= min(
        cascade
    )  # the peer's training is not cut deeper than the cascade's


def test_the_plan_follows_the_flags(tmp_path, monkeypatch):
    chosen = []

    def stop(d):
        chosen.append(d.plan)
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "capture", stop)
    for flags, plan in (([], demo.Plan()), (["--full"], demo.FULL), (["--quick"], demo.QUICK)):
        assert demo.main(["-o", str(tmp_path / "d"), *flags]) == 130
        assert chosen.pop() == plan
    with pytest.raises(SystemExit) as refused:
        demo.main(["-o", str(tmp_path / "d"), "--quick", "--full"])
    assert refused.value.code == 2
