"""`python -m graspdata.demo` never deletes a folder that is not a previous demo's output."""

from __future__ import annotations

import pytest

from graspdata import demo


def test_a_folder_with_other_files_is_refused_and_kept(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    (tmp_path / "sim.h5").write_text("")
    with pytest.raises(SystemExit, match=r"thesis\.tex"):
        demo.main(["-o", str(tmp_path)])
    assert (tmp_path / "thesis.tex").read_text() == "years of work"


def test_a_previous_demo_is_cleared(tmp_path):
    out = tmp_path / "demo"
    (out / "previews").mkdir(parents=True)
    (out / "sim.h5").write_text("")
    demo.clear(out)
    assert not out.exists()
    demo.clear(out)  # nothing there: nothing to do
