"""train.data.overlap: validation samples that are also training samples, by file content and by sample id."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from graspdata.errors import GraspDataError
from graspdata.format import GraspWriter
from tests.factories import make_sample
from tests.train.conftest import SPLIT
from train.data.overlap import check_disjoint, overlaps
from train.data.sources import select


def _write(path, ids, source_index=None, split=None):
    """A file of make_sample images under the given ids (and source_index, and one train/val/test split)."""
    with GraspWriter(path, (96, 128), depth_kind="camera_z", sources=[{"kind": "test"}]) as w:
        for k, sample_id in enumerate(ids):
            s = make_sample(50 + k)
            s.id = sample_id
            if source_index is not None:
                s.extra["source_index"] = np.int64(source_index[k])
            w.append(s.complete())
        if split:
            w.add_split("s", {p: np.asarray(v, np.int64) for p, v in split.items()})
    return path


def test_a_split_of_one_file_is_disjoint(tiny_file):
    selection = select([str(tiny_file)], SPLIT)
    assert overlaps(selection) == []
    check_disjoint(selection)


def test_validating_on_the_training_file_finds_its_training_samples(tmp_path, tiny_file):
    copy = tmp_path / "copy.h5"
    shutil.copy(tiny_file, copy)
    plain = select([str(tiny_file)], SPLIT)
    ids, train = plain.files[0].ids, plain.parts["train"][0]
    for val in (tiny_file, copy):  # the same file, or its copy under another name
        found = overlaps(select([str(tiny_file)], SPLIT, [str(val)], ""))
        assert [o.sample_id for o in found] == [ids[i] for i in train]
        assert {(o.kind, o.train_file, o.val_file) for o in found} == {("same file", tiny_file, val)}
    assert overlaps(select([str(tiny_file)], SPLIT, [str(copy)], f"{SPLIT}/val")) == []


def test_a_shared_id_in_another_file_is_found(tmp_path, tiny_file):
    other = _write(tmp_path / "other.h5", ["test/0000", "test/0001", "new/0"])
    train = select([str(tiny_file)], SPLIT).parts["train"][0]
    found = overlaps(select([str(tiny_file)], SPLIT, [str(other)], ""))
    expected = [sid for sid in ("test/0000", "test/0001") if int(sid[-4:]) in train.tolist()]
    assert [(o.sample_id, o.kind) for o in found] == [(sid, "same id") for sid in expected]


def test_rotations_of_one_image_on_both_sides_of_an_expanded_file(tmp_path):
    ids = ["a/r000", "a/r005", "b/r000", "b/r005", "c/g001/r000", "c/g001/r002.5"]
    split = {"train": [0, 2, 4], "val": [1, 3], "test": [5]}  # a, b: rotations on both sides
    expanded = _write(tmp_path / "expanded.h5", ids, source_index=[0, 0, 1, 1, 2, 2], split=split)
    found = overlaps(select([str(expanded)], "s"))
    assert [(o.sample_id, o.kind) for o in found] == [("a/r005", "same file"), ("b/r005", "same file")]
    base = _write(tmp_path / "base.h5", ["c", "d"])  # the image whose grasp 1 was cropped as c/g001/...
    found = overlaps(select([str(expanded)], "s/train", [str(base)], ""))
    assert [(o.sample_id, o.kind) for o in found] == [("c", "same id")]


def test_check_disjoint_is_one_line_naming_the_files(tmp_path, tiny_file):
    with pytest.raises(GraspDataError) as info:
        check_disjoint(select([str(tiny_file)], SPLIT, [str(tiny_file)], ""))
    message = str(info.value)
    assert message.startswith(f"{tiny_file}: 6 validation samples are also training samples (same file")
    assert "\n" not in message and ", ..." in message
