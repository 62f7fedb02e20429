"""GraspFile in real torch DataLoader workers (fork and spawn): the bytes a single process reads, exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.format import GraspFile
from tests.factories import make_file

FIELDS = ("rgb", "depth", "depth_filled", "instance_mask", "quality", "angle", "width", "camera_K")


class Samples(torch.utils.data.Dataset):
    """Every sample of several files, as (file, index, fields) records of raw bytes."""

    def __init__(self, paths: list[Path]):
        self.files = [GraspFile(p) for p in paths]
        self.index = [(k, i) for k, f in enumerate(self.files) for i in range(len(f))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, j: int) -> dict:
        k, i = self.index[j]
        f = self.files[k]
        values = f.read(i, FIELDS)
        g = f.grasps(i)
        return {
            "where": (k, i),
            "id": f.read(i, ("id",))["id"],
            **{name: values[name].tobytes() for name in FIELDS},
            "grasps": g.params.tobytes() + g.corners.tobytes() + g.positive.tobytes(),
        }


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> list[Path]:
    tmp = tmp_path_factory.mktemp("loader")
    plain = make_file(tmp / "plain.h5", n=5)
    scene, ynet = tmp / "scene-lazy.h5", tmp / "ynet-lazy.h5"
    expand(plain, scene, ExpandOptions("scene-5deg", step=60.0, lazy=True, progress=False))
    expand(plain, ynet, ExpandOptions("ynet-1deg", step=45.0, limit=3, lazy=True, progress=False))
    return [plain, scene, ynet]


@pytest.mark.parametrize("context", ["fork", pytest.param("spawn", marks=pytest.mark.slow)])
def test_two_workers_yield_the_single_process_bytes(files, context):
    dataset = Samples(files)
    for f in dataset.files:
        f.read(0, ("rgb",))  # the parent has open handles when the workers start
    want = [dataset[j] for j in range(len(dataset))]
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=None,
        shuffle=False,
        num_workers=2,
        multiprocessing_context=context,
        persistent_workers=False,
    )
    got = list(loader)
    assert len(got) == len(want) == 5 + 5 * 6 + 3 * 5 * 4
    kinds = {files[k].name for k, _ in (w["where"] for w in want)}
    assert kinds == {"plain.h5", "scene-lazy.h5", "ynet-lazy.h5"}
    for a, b in zip(got, want, strict=True):
        assert tuple(int(v) for v in a["where"]) == b["where"]
        assert a["id"] == b["id"]
        for name in (*FIELDS, "grasps"):
            assert a[name] == b[name], (b["where"], name)
    assert any(np.frombuffer(w["quality"], np.uint8).any() for w in want[5:])  # lazy labels were rendered
