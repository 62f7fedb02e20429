"""Factories that make small unified files and samples for tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from graspdata.format import GraspWriter
from graspdata.sample import Grasps, Sample


def make_sample(
    i: int = 0, size: tuple[int, int] = (96, 128), n_pos: int = 3, n_neg: int = 2, seed: int = 0
) -> Sample:
    """A random but reproducible sample: a blob on a table, holes in depth, positive and negative grasps."""
    rng = np.random.default_rng(seed + i)
    h, w = size
    rgb = np.full((h, w, 3), 180, np.uint8)
    centre = (int(w * rng.uniform(0.35, 0.65)), int(h * rng.uniform(0.35, 0.65)))
    cv2.circle(rgb, centre, min(h, w) // 6, (40, 90, 200), -1)
    depth = np.full((h, w), 0.7, np.float32)
    depth[rgb[..., 0] == 40] = 0.65
    depth[rng.random((h, w)) < 0.02] = np.nan
    m = n_pos + n_neg
    params = np.column_stack(
        [
            rng.uniform(0.3, 0.7, m) * w,
            rng.uniform(0.3, 0.7, m) * h,
            rng.uniform(0, np.pi, m),
            rng.uniform(10, 30, m),
            rng.uniform(4, 10, m),
        ]
    )
    positive = np.arange(m) < n_pos
    mask = (rgb[..., 0] == 40).astype(np.uint16)
    grasps = Grasps.from_params(params, positive, instance=np.ones(m, np.int32))
    return Sample(
        f"test/{i:04d}", rgb, depth, grasps, object_id=f"obj{i % 3}", source=f"mem://{i}", instance_mask=mask
    )


def make_file(
    path: Path, n: int = 6, size: tuple[int, int] = (96, 128), first: int = 0, **writer_kwargs
) -> Path:
    """A valid unified file of n samples (ids test/{first:04d} on)."""
    writer_kwargs.setdefault("depth_kind", "camera_z")
    with GraspWriter(path, size, sources=[{"kind": "test", "root": "mem"}], **writer_kwargs) as w:
        for i in range(first, first + n):
            w.append(make_sample(i, size).complete(writer_kwargs.get("quality_mode", "full")))
    return path


def load_fake(task: tuple[int, str]):
    """A converter loader for engine tests: task (i, 'ok' | 'bad' | 'warn' | 'big' | 'interrupt')."""
    from graspdata.convert.engine import Loaded
    from graspdata.errors import SampleError

    i, kind = task
    if kind == "bad":
        raise SampleError("truncated PNG", f"src/{i}.png")
    if kind == "interrupt":
        raise KeyboardInterrupt
    size = (192, 256) if kind == "big" else (96, 128)
    warnings = [f"src/{i}cpos.txt:5: rectangle with NaN corner dropped"] if kind == "warn" else []
    return Loaded(make_sample(i, size), warnings)
