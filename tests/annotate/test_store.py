"""Opening files for annotation (bad input included) and atomic saves."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import h5py
import pytest

from annotate.model import Create, EditError, Grasp
from annotate.session import Session
from annotate.store import Store
from graspdata.errors import FormatError
from graspdata.format import GraspFile
from graspdata.validate import validate_file


def test_not_an_hdf5_file(tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    with pytest.raises(FormatError, match="not an HDF5 file"):
        Store(path)


def test_hdf5_file_of_another_kind(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = [1, 2, 3]
    with pytest.raises(FormatError, match="not a unified grasp file"):
        Store(path)


def test_newer_format_version(grasp_file):
    with h5py.File(grasp_file, "r+") as f:
        f.attrs["format_version"] = 2
    with pytest.raises(FormatError, match="format version 2 is not supported"):
        Store(grasp_file)


def test_read_only_file_opens_read_only(grasp_file):
    grasp_file.chmod(0o444)
    session = Session(grasp_file)
    assert session.readonly and "not writable" in session.store.notice
    with pytest.raises(EditError, match="read-only"):
        session.model.apply(0, Create(Grasp.make(5, 5, 0, 10, 4)))
    assert session.save() is None


def test_readonly_flag(grasp_file):
    store = Store(grasp_file, readonly=True)
    assert store.readonly and "--readonly" in store.notice


def _bytes(path):
    return path.read_bytes()


def test_failed_save_leaves_the_previous_file_and_no_temporary(grasp_file, monkeypatch):
    session = Session(grasp_file)
    session.model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)))
    before = _bytes(grasp_file)

    def broken(*args):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(Store, "_write_annotations", broken)
    with pytest.raises(RuntimeError):
        session.save()
    assert _bytes(grasp_file) == before
    assert sorted(p.name for p in grasp_file.parent.iterdir()) == [grasp_file.name]
    assert session.model.dirty  # nothing was lost: the edit is still there to save
    monkeypatch.undo()
    session.save()
    assert len(GraspFile(grasp_file).grasps(2)) == 1


KILLED_SAVE = """
import os, signal, sys
from annotate.model import Create, Grasp
from annotate.session import Session
from annotate.store import Store

def die(self, src, out, edited):
    out.create_dataset("offsets", data=[0])  # half-written
    out.file.flush()
    os.kill(os.getpid(), signal.SIGKILL)

Store._write_grasps = die
session = Session(sys.argv[1])
session.model.apply(2, Create(Grasp.make(64, 48, 1.0, 30, 8)))
session.save()
"""


def test_kill_during_save_keeps_the_previous_file(grasp_file):
    before = _bytes(grasp_file)
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(KILLED_SAVE), str(grasp_file)], cwd=os.getcwd(), timeout=60
    )
    assert proc.returncode == -signal.SIGKILL
    assert _bytes(grasp_file) == before
    assert validate_file(grasp_file) == []
    leftovers = [p.name for p in grasp_file.parent.iterdir() if p != grasp_file]
    assert len(leftovers) == 1 and leftovers[0].startswith(
        f".{grasp_file.name}.tmp-"
    )  # never mistaken for the file


def test_a_lazy_expansion_opens_read_only_with_the_reason(grasp_file, tmp_path):
    from graspdata.cli import main

    lazy = tmp_path / "lazy.h5"
    expand = ["expand", str(grasp_file), "--scheme", "scene-5deg", "--step", "90", "--lazy", "-o", str(lazy)]
    assert main([*expand, "--quiet"]) == 0
    before = _bytes(lazy)
    session = Session(lazy)
    assert session.readonly
    notice = session.store.notice
    assert "\n" not in notice and "lazy expansion" in notice and "graspdata merge" in notice
    with pytest.raises(EditError, match="read-only"):
        session.model.apply(0, Create(Grasp.make(5, 5, 0, 10, 4)))
    assert session.close() is None
    assert _bytes(lazy) == before
