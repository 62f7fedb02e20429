"""Seeded, reproducible dataset splits: image-wise or object-wise, k-fold or by fractions.

The units (samples for `image`, or source images in an expanded file; distinct object ids for `object`,
which an expansion carries from its source) are shuffled with
`numpy.random.default_rng(seed).permutation` (PCG64: the same seed gives the same split on every machine) and
cut into K folds (`fold0..fold{K-1}`, `numpy.array_split`) or into `train`/`val`/`test` by fractions.
Every sample lands in exactly one part; each part is stored as ascending int64 sample indices under
/splits/<name>/<part> (see docs/splits.md).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, write_split
from graspdata.rewrite import rewritten

KINDS = ("image", "object")
FRACTION_PARTS = {2: ("train", "test"), 3: ("train", "val", "test")}
_NAME = re.compile(r"[A-Za-z0-9_.+-]+")


@dataclass(frozen=True)
class SplitSpec:
    """What split to make; invalid values raise ValueError with a one-line reason."""

    kind: str
    seed: int = 0
    folds: int | None = None
    fractions: tuple[float, ...] | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, not {self.kind!r}")
        if not _is_int(self.seed) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, not {self.seed!r}")
        if (self.folds is None) == (self.fractions is None):
            raise ValueError("give exactly one of folds or fractions")
        if self.folds is not None and (not _is_int(self.folds) or self.folds < 2):
            raise ValueError(f"folds must be an integer >= 2, not {self.folds!r}")
        if self.fractions is not None:
            object.__setattr__(self, "fractions", check_fractions(self.fractions))
        if self.name is not None and (not _NAME.fullmatch(str(self.name)) or set(self.name) == {"."}):
            raise ValueError(f"name must be letters, digits and _ . + - only, not {self.name!r}")

    @property
    def label(self) -> str:
        """The split's name: the given one, else e.g. 'image-5fold-seed0' or 'object-80-10-10-seed0'."""
        if self.name:
            return self.name
        if self.folds is not None:
            return f"{self.kind}-{self.folds}fold-seed{self.seed}"
        return f"{self.kind}-{'-'.join(f'{100 * f:g}' for f in self.fractions)}-seed{self.seed}"

    @property
    def parts(self) -> tuple[str, ...]:
        if self.folds is not None:
            return tuple(f"fold{k}" for k in range(self.folds))
        return FRACTION_PARTS[len(self.fractions)]

    def attrs(self) -> dict[str, Any]:
        how = {"folds": self.folds} if self.folds is not None else {"fractions": np.asarray(self.fractions)}
        return {"kind": self.kind, "seed": self.seed, **how}


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def check_fractions(values: Sequence[Any]) -> tuple[float, ...]:
    """2 (train, test) or 3 (train, val, test) fractions in [0, 1] that sum to 1."""
    try:
        fractions = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"fractions must be numbers, not {values!r}") from None
    if len(fractions) not in FRACTION_PARTS:
        raise ValueError(f"give 2 (train,test) or 3 (train,val,test) fractions, not {len(fractions)}")
    if not all(0 < f <= 1 for f in fractions) or abs(sum(fractions) - 1) > 1e-6:
        raise ValueError(f"fractions must be > 0 and sum to 1, not {','.join(map(str, fractions))}")
    return fractions


def parse_fractions(text: str) -> tuple[float, ...]:
    """'0.8,0.1,0.1' -> (0.8, 0.1, 0.1)."""
    return check_fractions(text.split(","))


def make_split(
    spec: SplitSpec,
    object_ids: Sequence[str],
    sample_ids: Sequence[str] | None = None,
    images: Sequence[int] | None = None,
) -> dict[str, np.ndarray]:
    """part -> ascending sample indices; raises ValueError when the split cannot be made.

    `images` names the source image of each sample (an expanded file's /samples/source_index): an image-wise
    split then shuffles source images, so the rotations and crops of one image never land in two parts.
    """
    n = len(object_ids)
    if spec.kind == "image" and images is None:
        unit_of = np.arange(n)
        n_units, unit = n, "samples"
    elif spec.kind == "image":
        n_units, unit_of = _units(np.asarray(images))
        unit = "source images"
    else:
        _check_object_ids(object_ids, sample_ids)
        n_units, unit_of = _units(np.asarray(object_ids, dtype=str))
        unit = "objects"
    if spec.folds is not None and spec.folds > n_units:
        raise ValueError(f"{spec.folds} folds need at least {spec.folds} {unit}; the file has {n_units}")
    chunks = _cut(np.random.default_rng(spec.seed).permutation(n_units), spec)
    parts = {}
    for part, chunk in zip(spec.parts, chunks, strict=True):
        if len(chunk) == 0:
            raise ValueError(f"part {part} of split {spec.label} would be empty ({n_units} {unit})")
        parts[part] = np.flatnonzero(np.isin(unit_of, chunk)).astype(np.int64)
    return parts


def _units(keys: np.ndarray) -> tuple[int, np.ndarray]:
    """How many distinct keys, and each sample's unit (its key's rank in numpy.unique's order)."""
    units, unit_of = np.unique(keys, return_inverse=True)
    return len(units), unit_of


def _cut(order: np.ndarray, spec: SplitSpec) -> list[np.ndarray]:
    if spec.folds is not None:
        return np.array_split(order, spec.folds)
    bounds = np.rint(np.cumsum(spec.fractions) * len(order)).astype(int)
    return np.split(order, bounds[:-1])


def _check_object_ids(object_ids: Sequence[str], sample_ids: Sequence[str] | None) -> None:
    unknown = [i for i, o in enumerate(object_ids) if not str(o).strip()]
    if unknown:
        first = unknown[0] if sample_ids is None else f"{unknown[0]} ({sample_ids[unknown[0]]})"
        raise ValueError(
            f"an object-wise split needs the object id of every sample; {len(unknown)} of "
            f"{len(object_ids)} samples have none (first: sample {first}); use --kind image"
        )


def compute_splits(path: str | Path, specs: Sequence[SplitSpec]) -> dict[str, dict[str, np.ndarray]]:
    """name -> part -> indices for each spec, from the object ids (and source images) in the file at `path`."""
    with GraspFile(path) as f:
        object_ids = f.h5["samples/object_id"].asstr()[:].tolist()
        sample_ids = f.ids
        images = f.h5["samples/source_index"][:] if "source_index" in f.h5["samples"] else None
    try:
        return {spec.label: make_split(spec, object_ids, sample_ids, images) for spec in specs}
    except ValueError as exc:
        raise GraspDataError(str(exc), path) from None


def add_splits(
    path: str | Path, specs: Sequence[SplitSpec], *, in_place: bool = False
) -> dict[str, dict[str, np.ndarray]]:
    """Compute and store the splits; atomically (on a copy) unless `in_place` (for an unpublished file)."""
    computed = compute_splits(path, specs)
    if in_place:
        with h5py.File(path, "r+") as h5:
            _store(h5, specs, computed)
    else:
        with rewritten(path) as h5:
            _store(h5, specs, computed)
    return computed


def _store(h5: h5py.File, specs: Sequence[SplitSpec], computed: dict[str, dict[str, np.ndarray]]) -> None:
    for spec in specs:
        write_split(h5, spec.label, computed[spec.label], spec.attrs())


REVIEWED = "reviewed"  # the split of reviewed (train) and not yet reviewed (test) samples


def add_reviewed_split(path: str | Path) -> dict[str, np.ndarray]:
    """Store /splits/reviewed: `train` the samples marked reviewed in the annotator, `test` the others."""
    with GraspFile(path) as f:
        if "annotations/reviewed" not in f.h5:
            raise GraspDataError(
                "no review marks (/annotations/reviewed); review samples in grasp-annotate", path
            )
        reviewed = f.h5["annotations/reviewed"][:].astype(bool)
    if not reviewed.any() or reviewed.all():
        raise GraspDataError(
            f"{'no' if not reviewed.any() else 'every'} sample is reviewed: a reviewed split needs both parts",
            path,
        )
    parts = {"train": np.flatnonzero(reviewed), "test": np.flatnonzero(~reviewed)}
    with rewritten(path) as h5:
        write_split(h5, REVIEWED, parts, {"kind": REVIEWED})
    return parts
