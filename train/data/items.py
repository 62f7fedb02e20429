"""The items a dataset iterates: samples, positive grasps or objects of the samples of a split part."""

from __future__ import annotations

import numpy as np

from graspdata.errors import GraspDataError
from train.data.sources import Selection


def _table(selection: Selection, f: int, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    h5 = selection.files[f].h5
    return {name: h5[f"grasps/{name}"][:] for name in names}


def positive_grasps(selection: Selection, part: str) -> np.ndarray:
    """(K, 3) rows (file, sample, grasp index within the sample) of every positive grasp of the part."""
    rows = []
    for f, samples in enumerate(selection.parts[part]):
        t = _table(selection, f, ("offsets", "positive"))
        lo, hi = t["offsets"][samples], t["offsets"][samples + 1]
        for i, a, b in zip(samples.tolist(), lo.tolist(), hi.tolist(), strict=True):
            for j in np.flatnonzero(t["positive"][a:b]).tolist():
                rows.append((f, i, j))
    if not rows:
        raise GraspDataError(
            f"the {part} part holds no positive grasps; label some (grasp-annotate, graspdata capture)",
            selection.files[0].path,
        )
    return np.asarray(rows, np.int64)


def objects_with_grasps(selection: Selection, part: str) -> np.ndarray:
    """(K, 3) rows (file, sample, instance) of every object (instance >= 1) with a positive grasp."""
    rows = []
    for f, samples in enumerate(selection.parts[part]):
        t = _table(selection, f, ("offsets", "positive", "instance"))
        for i in samples.tolist():
            a, b = t["offsets"][i], t["offsets"][i + 1]
            ids = np.unique(t["instance"][a:b][t["positive"][a:b]])
            rows += [(f, i, int(k)) for k in ids if k >= 1]
    if not rows:
        raise GraspDataError(
            f"the {part} part has no object (instance mask) with a positive grasp; Q-Net needs both "
            "(graspdata capture writes them; for other data see docs/train.md)",
            selection.files[0].path,
        )
    return np.asarray(rows, np.int64)


def samples_of(selection: Selection, part: str) -> np.ndarray:
    """(K, 2) rows (file, sample) of the part."""
    rows = selection.samples(part)
    if not len(rows):
        raise GraspDataError(f"the split's {part} part is empty", selection.files[0].path)
    return rows
