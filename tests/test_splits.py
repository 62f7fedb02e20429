"""Seeded splits: fixed expected indices, partitions, object grouping, refusals, atomic storage."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata.cli import main
from graspdata.format import GraspFile, GraspWriter
from graspdata.sample import Grasps, Sample
from graspdata.splits import SplitSpec, add_splits, make_split, parse_fractions
from graspdata.validate import validate_file

OBJECTS = ["a", "a", "b", "b", "c", "d", "d"]


def make_file(path: Path, object_ids: list[str]) -> Path:
    """A tiny valid unified file with one sample per object id."""
    size = (8, 8)
    with GraspWriter(path, size, depth_kind="camera_z", sources=[{"kind": "test", "root": "mem"}]) as w:
        for i, object_id in enumerate(object_ids):
            grasps = Grasps.from_params(np.array([[4.0, 4.0, 0.5, 4.0, 2.0]]), np.ones(1, bool))
            rgb = np.full((*size, 3), i, np.uint8)
            depth = np.full(size, 0.5, np.float32)
            w.append(Sample(f"test/{i}", rgb, depth, grasps, object_id=object_id).complete())
    return path


def as_lists(parts: dict[str, np.ndarray]) -> dict[str, list[int]]:
    return {part: index.tolist() for part, index in parts.items()}


def test_fixed_indices_for_fixed_seed() -> None:
    """The same seed gives these exact splits on any machine (numpy's PCG64 default_rng)."""
    assert as_lists(make_split(SplitSpec("image", 0, folds=3), [""] * 7)) == {
        "fold0": [2, 3, 4],
        "fold1": [5, 6],
        "fold2": [0, 1],
    }
    assert as_lists(make_split(SplitSpec("object", 1, folds=2), OBJECTS)) == {
        "fold0": [0, 1, 2, 3],
        "fold1": [4, 5, 6],
    }
    assert as_lists(make_split(SplitSpec("image", 0, fractions=(0.6, 0.2, 0.2)), [""] * 10)) == {
        "train": [2, 3, 4, 5, 6, 7],
        "val": [0, 9],
        "test": [1, 8],
    }


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 60),
    folds=st.integers(2, 8),
    seed=st.integers(0, 2**32),
    kind=st.sampled_from(["image", "object"]),
)
def test_folds_partition_the_samples(n: int, folds: int, seed: int, kind: str) -> None:
    object_ids = [f"obj{i % 5}" for i in range(n)]
    n_units = n if kind == "image" else len(set(object_ids))
    spec = SplitSpec(kind, seed, folds=folds)
    if folds > n_units:
        with pytest.raises(ValueError, match="folds need at least"):
            make_split(spec, object_ids)
        return
    parts = make_split(spec, object_ids)
    assert list(parts) == [f"fold{k}" for k in range(folds)]
    everything = np.concatenate(list(parts.values()))
    assert sorted(everything.tolist()) == list(range(n))
    assert all(index.dtype == np.int64 and (np.diff(index) > 0).all() for index in parts.values())
    owners = {}
    for part, index in parts.items():
        for obj in {object_ids[i] for i in index}:
            owners.setdefault(obj, set()).add(part)
    if kind == "object":
        assert all(len(p) == 1 for p in owners.values())


def test_fractions_sizes_and_groups() -> None:
    ids = [f"o{i // 2}" for i in range(40)]  # 20 objects, 2 samples each
    parts = make_split(SplitSpec("object", 3, fractions=(0.8, 0.1, 0.1)), ids)
    assert [len(parts[p]) for p in ("train", "val", "test")] == [32, 4, 4]
    groups = [{ids[i] for i in parts[p]} for p in parts]
    assert not (groups[0] & groups[1]) and not (groups[0] & groups[2]) and not (groups[1] & groups[2])
    assert list(make_split(SplitSpec("image", 0, fractions=(0.75, 0.25)), ids)) == ["train", "test"]


def test_seed_changes_the_split() -> None:
    a = make_split(SplitSpec("image", 0, folds=2), [""] * 20)
    b = make_split(SplitSpec("image", 1, folds=2), [""] * 20)
    assert a["fold0"].tolist() != b["fold0"].tolist()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "scene", "folds": 5}, "kind must be one of"),
        ({"kind": "image"}, "exactly one of folds or fractions"),
        ({"kind": "image", "folds": 5, "fractions": (0.5, 0.5)}, "exactly one"),
        ({"kind": "image", "folds": 1}, "folds must be an integer >= 2"),
        ({"kind": "image", "folds": 5, "seed": -1}, "seed must be"),
        ({"kind": "image", "fractions": (0.5, 0.6)}, "sum to 1"),
        ({"kind": "image", "fractions": (1.0,)}, "give 2"),
        ({"kind": "image", "folds": 5, "name": "a/b"}, "name must be"),
    ],
)
def test_invalid_specs(kwargs, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SplitSpec(**kwargs)


def test_names_and_attrs() -> None:
    assert SplitSpec("image", 0, folds=5).label == "image-5fold-seed0"
    assert SplitSpec("object", 2, fractions=parse_fractions("0.8,0.1,0.1")).label == "object-80-10-10-seed2"
    assert SplitSpec("image", 0, folds=5, name="mine").label == "mine"
    assert SplitSpec("object", 7, folds=3).attrs() == {"kind": "object", "seed": 7, "folds": 3}


def test_empty_fraction_part_is_refused() -> None:
    with pytest.raises(ValueError, match=r"part test of split .* would be empty"):
        make_split(SplitSpec("object", 0, fractions=(0.8, 0.1, 0.1)), OBJECTS)


def test_command_stores_split(tmp_path: Path, capsys) -> None:
    path = make_file(tmp_path / "f.h5", OBJECTS)
    assert main(["split", str(path), "--kind", "object", "--folds", "2", "--seed", "1"]) == 0
    assert "object-2fold-seed1" in capsys.readouterr().out
    assert main(["split", str(path), "--kind", "image", "--fractions", "0.6,0.2,0.2", "--name", "fr"]) == 0
    with GraspFile(path) as f:
        splits = f.splits()
        attrs = dict(f.h5["splits/fr"].attrs)
    assert as_lists(splits["object-2fold-seed1"]) == {"fold0": [0, 1, 2, 3], "fold1": [4, 5, 6]}
    assert set(splits["fr"]) == {"train", "val", "test"}
    assert attrs["kind"] == "image" and attrs["seed"] == 0
    np.testing.assert_allclose(attrs["fractions"], [0.6, 0.2, 0.2])
    assert validate_file(path) == []
    assert not list(tmp_path.glob(".*tmp*"))


def test_unknown_object_ids_refused_with_one_line(tmp_path: Path, capsys) -> None:
    path = make_file(tmp_path / "f.h5", ["a", "", "b"])
    before = path.read_bytes()
    assert main(["split", str(path), "--kind", "object", "--folds", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert str(path) in err and "1 of 3 samples have none" in err and "test/1" in err
    assert path.read_bytes() == before


def test_not_a_grasp_file(tmp_path: Path, capsys) -> None:
    path = tmp_path / "x.h5"
    path.write_bytes(b"nope")
    assert main(["split", str(path), "--kind", "image", "--folds", "2"]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err


def test_failed_write_leaves_file_untouched(tmp_path: Path, monkeypatch) -> None:
    path = make_file(tmp_path / "f.h5", OBJECTS)
    add_splits(path, [SplitSpec("image", 0, folds=2)])
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("graspdata.splits.write_split", boom)
    with pytest.raises(KeyboardInterrupt):
        add_splits(path, [SplitSpec("image", 1, folds=3)])
    assert path.read_bytes() == before
    assert not list(tmp_path.glob(".*tmp*"))


CRASH = """
import os, sys
import graspdata.format as fmt, graspdata.splits as splits
def crash(h5, name, parts, attrs):
    h5.create_group("splits/" + name).create_dataset("fold0", data=[0, 1])
    h5.flush()
    os._exit(9)
splits.write_split = crash
splits.add_splits(sys.argv[1], [splits.SplitSpec("object", 0, folds=2)])
"""


def test_hard_crash_mid_write_leaves_original_valid(tmp_path: Path) -> None:
    """A process killed while it writes a split (no cleanup runs) leaves the original file as it was."""
    path = make_file(tmp_path / "f.h5", OBJECTS)
    before = path.read_bytes()
    result = subprocess.run([sys.executable, "-c", CRASH, str(path)], capture_output=True)
    assert result.returncode == 9
    assert path.read_bytes() == before
    assert validate_file(path) == []


@pytest.mark.parametrize("kind", ["image", "object"])
@pytest.mark.parametrize("scheme", ["scene-5deg", "ynet-1deg"])
def test_expanded_files_keep_each_source_image_in_one_part(tmp_path, kind, scheme) -> None:
    from graspdata.expand.options import ExpandOptions
    from graspdata.expand.run import expand

    src = make_file(tmp_path / "src.h5", ["a", "b", "b", "c", "d", "e", "e", "f"])
    out = tmp_path / "expanded.h5"
    expand(src, out, ExpandOptions(scheme, step=90.0 if scheme == "scene-5deg" else 45.0, progress=False))
    for spec in (SplitSpec(kind, 3, folds=3), SplitSpec(kind, 0, fractions=(0.5, 0.25, 0.25))):
        parts = add_splits(out, [spec])[spec.label]
        with GraspFile(out) as f:
            source = f.h5["samples/source_index"][:]
            objects = f.h5["samples/object_id"].asstr()[:]
        owner: dict[int, str] = {}
        for part, index in parts.items():
            for s in set(source[index].tolist()):
                assert owner.setdefault(s, part) == part, f"source image {s} is in {owner[s]} and {part}"
        assert len(owner) == 8 and sum(map(len, parts.values())) == len(source)
        if kind == "object":
            assert all(
                len({objects[i] for i in index} & set(objects[other])) == 0
                for part, index in parts.items()
                for p2, other in parts.items()
                if p2 != part
            )
    assert validate_file(out) == []
