"""Content ids of unified files: one file under two names is one content; a relabelled file is another."""

from __future__ import annotations

import shutil

import h5py

from graspdata.format import GraspFile
from train.fingerprint import content_id, fingerprint


def _id(path) -> str:
    with h5py.File(path, "r") as h5:
        return content_id(h5)


def test_a_copy_has_the_same_content_id_and_a_relabelled_file_another(tmp_path, tiny_file):
    copy = tmp_path / "copy.h5"
    shutil.copy(tiny_file, copy)
    assert _id(copy) == _id(tiny_file)
    with h5py.File(copy, "r+") as h5:
        h5["grasps/params"][0, 2] += 0.5  # one rectangle turned, same size on disk
    assert copy.stat().st_size == tiny_file.stat().st_size
    assert _id(copy) != _id(tiny_file)


def test_a_fingerprint_names_the_path_its_size_and_content(tiny_file):
    with GraspFile(tiny_file) as f:
        assert fingerprint(f) == {
            "path": str(tiny_file),
            "size": tiny_file.stat().st_size,
            "content_id": _id(tiny_file),
        }
