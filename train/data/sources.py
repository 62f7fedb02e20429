"""What a run trains and validates on: unified files (or datasets.yaml names) and the parts of one split.

`--split NAME` names a split stored in every file (graspdata split). Its parts map to train / val / test:
- parts train, val, test: used as they are;
- parts train, test: val is carved from train (every tenth source group of a fixed permutation, seed 0);
- folds fold0..foldK-1: `NAME/foldI` makes fold I the test part and the next fold (I+1 mod K) the val part; the
  other folds train. `NAME` alone means `NAME/fold0`. With `val_fold=False` (cross-validation without model
  selection) every fold but the test fold trains, and validation reads the training part (a training-fit
  figure that decides nothing: keep_best must be off).
The test part is never read by training (docs/train.md). `extra_data`: files of which every sample trains,
next to the split's training part (for example simulated scenes beside a real dataset's folds).

With `val_data` (files that validate, e.g. scenes of held-out objects), training uses every sample of `data`
(or the train part of `split`, when given) and validation every sample of `val_data` (or the part
`val_split` = NAME/PART of them).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.registry import DEFAULT_REGISTRY, load_registry

PARTS = ("train", "val", "test")
VAL_EVERY = 10  # a two-part split gives one source group in VAL_EVERY of its train part to val


@dataclass
class Selection:
    """The files of a run and, per part, the sample indices of each file."""

    files: list[GraspFile]
    parts: dict[str, list[np.ndarray]]
    split: str
    extra: int = 0  # the last `extra` files are extra_data (every sample trains)

    def samples(self, part: str) -> np.ndarray:
        """(K, 2) int64 rows (file index, sample index) of a part, file by file in ascending order."""
        rows = [np.stack([np.full(len(ix), f), ix], 1) for f, ix in enumerate(self.parts[part])]
        return np.concatenate(rows).astype(np.int64) if rows else np.zeros((0, 2), np.int64)


def resolve_paths(entries: list[str], registry: Path = DEFAULT_REGISTRY) -> list[Path]:
    """Each entry as a file: an existing path, or the output of a datasets.yaml entry of that name."""
    if not entries:
        raise GraspDataError("no training data: give --data FILE_OR_NAME (or data: in the config)")
    out, names = [], None
    for entry in entries:
        path = Path(entry)
        if path.suffix in (".h5", ".hdf5") or path.exists():
            if not path.is_file():
                raise GraspDataError("no such file", path)
            out.append(path)
            continue
        names = names if names is not None else (load_registry(registry) if registry.is_file() else {})
        if entry not in names:
            raise GraspDataError(f"{entry!r} is neither a file nor a dataset of {registry}")
        if not names[entry].output.is_file():
            raise GraspDataError(
                f"dataset {entry!r} is not converted yet; run: graspdata convert --dataset {entry}",
                names[entry].output,
            )
        out.append(names[entry].output)
    return out


def select(
    entries: list[str],
    split: str,
    val_entries: list[str] | None = None,
    val_split: str = "",
    registry: Path = DEFAULT_REGISTRY,
    extra: list[str] | None = None,
    val_fold: bool = True,
) -> Selection:
    """Open the files and resolve `split` (NAME or NAME/PART) in each, or train on `entries` and validate on
    `val_entries`; every sample of the `extra` files trains as well."""
    files = [GraspFile(p) for p in resolve_paths(entries, registry)]
    if val_entries:
        selection = _train_val(
            files, split, [GraspFile(p) for p in resolve_paths(val_entries, registry)], val_split
        )
    else:
        name, _, fold = split.partition("/")
        per_file = [_parts(f, name, fold, val_fold) for f in files]
        label = split or next(iter(files[0].splits()), "")
        selection = Selection(files, {p: [parts[p] for parts in per_file] for p in PARTS}, label)
    return with_extra(selection, [GraspFile(p) for p in resolve_paths(extra, registry)] if extra else [])


def scoring(entries: list[str], spec: str = "", registry: Path = DEFAULT_REGISTRY) -> Selection:
    """A selection that only validates: every sample of `entries`, or the part `spec` (NAME/PART) of each: what
    `grasp-train score` scores a trained network on. Only `grasp-train score` takes it, and nothing trains; its
    train part names the same samples because a task builds its training set (and checks its labels) beside
    the validation set, lazily."""
    files = [GraspFile(p) for p in resolve_paths(entries, registry)]
    val = [_part(f, spec, "") for f in files]
    empty = [np.zeros(0, np.int64)] * len(files)
    return Selection(files, {"train": val, "val": val, "test": empty}, f"score {spec or 'all'}")


def with_extra(selection: Selection, extra: list[GraspFile]) -> Selection:
    """The selection with every sample of the `extra` files added to its training part."""
    if not extra:
        return selection
    empty = np.zeros(0, np.int64)
    parts = {
        "train": [*selection.parts["train"], *(np.arange(len(f), dtype=np.int64) for f in extra)],
        "val": [*selection.parts["val"], *[empty] * len(extra)],
        "test": [*selection.parts["test"], *[empty] * len(extra)],
    }
    label = f"{selection.split} + {', '.join(f.path.name for f in extra)}"
    return Selection([*selection.files, *extra], parts, label, len(extra))


def _train_val(files: list[GraspFile], split: str, val_files: list[GraspFile], val_split: str) -> Selection:
    train = [_part(f, split, "train") for f in files]
    val = [_part(f, val_split, "") for f in val_files]
    empty = [np.zeros(0, np.int64)]
    parts = {"train": train + empty * len(val_files), "val": empty * len(files) + val}
    parts["test"] = empty * (len(files) + len(val_files))
    label = f"{split or 'all'} | val {val_split or 'all'}"
    return Selection(files + val_files, parts, label)


def _part(f: GraspFile, spec: str, default: str) -> np.ndarray:
    """Sample indices of NAME/PART (NAME alone: its `default` part; empty spec: every sample)."""
    if not spec:
        return np.arange(len(f), dtype=np.int64)
    name, _, part = spec.partition("/")
    stored = f.splits()
    part = part or default
    if name not in stored or part not in stored[name]:
        have = ", ".join(f"{n}/{p}" for n in stored for p in stored[n]) or "none"
        raise GraspDataError(f"no split part {name}/{part} (the file has: {have})", f.path)
    return np.sort(stored[name][part])


def _parts(f: GraspFile, name: str, fold: str, val_fold: bool = True) -> dict[str, np.ndarray]:
    stored = f.splits()
    if not name:
        if len(stored) != 1:
            have = ", ".join(stored) or "none"
            raise GraspDataError(f"name the split to train on with --split (the file has: {have})", f.path)
        name = next(iter(stored))
    if name not in stored:
        have = (
            ", ".join(stored)
            or "none; make one with graspdata split FILE --kind image --fractions 0.8,0.1,0.1"
        )
        raise GraspDataError(f"no split {name!r} (the file has: {have})", f.path)
    parts = stored[name]
    if set(parts) == set(PARTS):
        return {p: np.sort(parts[p]) for p in PARTS}
    if set(parts) == {"train", "test"}:
        train, val = _carve(f, np.sort(parts["train"]))
        return {"train": train, "val": val, "test": np.sort(parts["test"])}
    folds = sorted(parts, key=lambda p: int(p[4:]) if p[4:].isdigit() else -1)
    least = 3 if val_fold else 2  # a validation fold of its own needs a third fold
    if not all(p.startswith("fold") and p[4:].isdigit() for p in folds) or len(folds) < least:
        raise GraspDataError(
            f"split {name!r} has parts {', '.join(folds)}; training needs train/val/test or >= {least} folds",
            f.path,
        )
    test = fold or folds[0]
    if test not in parts:
        raise GraspDataError(f"split {name!r} has no part {test!r} (it has {', '.join(folds)})", f.path)
    if not val_fold:
        train = np.sort(np.concatenate([parts[p] for p in folds if p != test]))
        return {"train": train, "val": train, "test": np.sort(parts[test])}
    val = folds[(folds.index(test) + 1) % len(folds)]
    train = np.sort(np.concatenate([parts[p] for p in folds if p not in (test, val)]))
    return {"train": train, "val": np.sort(parts[val]), "test": np.sort(parts[test])}


def _carve(f: GraspFile, train: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a train part into train and val by source group (source_index where the file has it)."""
    groups = f.h5["samples/source_index"][:][train] if "source_index" in f.h5["samples"] else train
    units = np.unique(groups)
    chosen = np.random.default_rng(0).permutation(units)[::VAL_EVERY]
    val = np.isin(groups, chosen)
    return train[~val], train[val]
