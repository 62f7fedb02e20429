"""`python -m evaluate.demo` never deletes a folder that is not a previous demo's output."""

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
