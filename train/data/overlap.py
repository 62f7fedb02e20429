"""Samples on both sides of a run: validation samples that are also training samples of the same selection.

Two keys find them, across all the selection's files:
- the file's content (train.fingerprint.content_id) and the sample's source group: the same file under two names
  (or twice), or rotations of one image on both sides of a split of an expanded file ("same file");
- the sample's source id: /samples/id without the suffix `graspdata expand` adds (`/r005`, `/g003/r005`), so a
  sample converted into two files, or an expanded file trained beside its base file, is found ("same id").
An expanded file's source group is /samples/source_index; elsewhere each sample is its own group.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from train.data.sources import Selection
from train.fingerprint import content_id

EXPANSION = re.compile(r"(/g\d{3,})?/r\d{3}(\.\d+)?$")  # graspdata.expand's id suffixes (base.tag)
SHOWN = 3  # ids named in the error


@dataclass(frozen=True)
class Overlap:
    """A validation sample that is also a training sample: its id, the two files, how it was found."""

    sample_id: str
    train_file: Path
    val_file: Path
    kind: str  # "same file" or "same id"


def _keys(f: GraspFile, rows: np.ndarray) -> list[tuple[str, str, int]]:
    """(sample id, source id, source group) of each of `rows`."""
    ids = f.ids
    expanded = "source_index" in f.h5["samples"]
    groups = f.h5["samples/source_index"][:][rows] if expanded else rows
    return [
        (ids[i], EXPANSION.sub("", ids[i]) if expanded else ids[i], int(g))
        for i, g in zip(rows.tolist(), groups.tolist(), strict=True)
    ]


def overlaps(selection: Selection, part: str = "val") -> list[Overlap]:
    """Every sample of the held-out `part` (val or test) of `selection` that is also one of its training samples
    (module docstring)."""
    contents = [content_id(f.h5) for f in selection.files]
    by_content: dict[tuple[str, int], int] = {}
    by_source: dict[str, int] = {}
    for k, rows in enumerate(selection.parts["train"]):
        for _, source, group in _keys(selection.files[k], rows):
            by_content.setdefault((contents[k], group), k)
            by_source.setdefault(source, k)
    out = []
    for k, rows in enumerate(selection.parts[part]):
        for sample_id, source, group in _keys(selection.files[k], rows):
            hit, kind = by_content.get((contents[k], group)), "same file"
            if hit is None:
                hit, kind = by_source.get(source), "same id"
            if hit is not None:
                out.append(Overlap(sample_id, selection.files[hit].path, selection.files[k].path, kind))
    return out


def check_disjoint(selection: Selection, part: str = "val") -> None:
    """Refuse, in one line naming the files, a selection whose `part` (val or test) samples are also training
    samples (a file given as extra_data beside its own split, say)."""
    found = overlaps(selection, part)
    if not found:
        return
    first = found[0]
    shown = ", ".join(o.sample_id for o in found[:SHOWN]) + (", ..." if len(found) > SHOWN else "")
    fix = {"val": "validate on other samples (val_data, val_split, or a split's val part)",
           "test": "train on other samples (no test-part file as extra_data)"}[part]  # fmt: skip
    name = {"val": "validation", "test": "test"}[part]
    raise GraspDataError(
        f"{len(found)} {name} samples are also training samples ({first.kind} as in {first.train_file}: "
        f"{shown}); {fix}",
        first.val_file,
    )
