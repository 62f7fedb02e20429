"""Helpers shared by the benchmark scripts: timing, the real-data location, ratio printing, synthetic files."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import h5py
import numpy as np

from graspdata.format import GraspWriter
from graspdata.sample import Grasps, Sample

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
DEMO = Path(__file__).resolve().parents[1] / "demo" / "bundles"  # what `make demo` leaves
SIZE = (480, 640)  # a Cornell-sized synthetic image


def bundle_arguments(parser: argparse.ArgumentParser, peer: bool = True) -> None:
    """--model (default: the demo's cascade) and, with `peer`, --peer (the demo's peer, GG-CNN2)."""
    parser.add_argument("--model", type=Path, default=DEMO / "cascade")
    if peer:
        parser.add_argument("--peer", type=Path, default=DEMO / "ggcnn2")


def best_of(fn: Callable[[], object], repeats: int = 3) -> float:
    """Fastest wall time of `repeats` runs of fn (the least disturbed by a noisy machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def report(
    name: str, rate: float, baseline_name: str, baseline_rate: float, unit: str, target: float
) -> bool:
    """Print a rate next to its same-run baseline and whether the ratio meets the target."""
    ratio = rate / baseline_rate
    verdict = "ok" if ratio >= target else "BELOW TARGET"
    print(
        f"{name}: {rate:.1f} {unit}  |  {baseline_name}: {baseline_rate:.1f} {unit}  |  "
        f"ratio {ratio:.2f}x (target >= {target}x) {verdict}"
    )
    return ratio >= target


def synthetic_sample(i: int, grasps: int) -> Sample:
    """A table with boxes: smooth shading plus sensor noise, so it compresses like a photograph."""
    rng = np.random.default_rng(i)
    h, w = SIZE
    shade = cv2.resize(rng.random((6, 8)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    rgb = np.dstack([shade * 120 + 60 + 20 * c for c in range(3)])
    depth = np.full((h, w), 0.7, np.float32) + np.linspace(0, 0.05, h, dtype=np.float32)[:, None]
    mask = np.zeros((h, w), np.uint16)
    for k in range(1, 4):
        x, y = rng.integers(120, 480), rng.integers(100, 340)
        box = cv2.boxPoints(((float(x), float(y)), (80.0, 50.0), float(rng.uniform(0, 180)))).astype(np.int32)
        cv2.fillPoly(rgb, [box], tuple(float(v) for v in rng.integers(30, 220, 3)))
        cv2.fillPoly(depth, [box], 0.62)
        cv2.fillPoly(mask, [box], k)
    rgb = np.clip(rgb + rng.normal(0, 3, rgb.shape), 0, 255).astype(np.uint8)
    depth[rng.random((h, w)) < 0.01] = np.nan
    params = np.column_stack(
        [
            rng.uniform(150, 490, grasps),
            rng.uniform(120, 360, grasps),
            rng.uniform(0, np.pi, grasps),
            rng.uniform(30, 70, grasps),
            rng.uniform(12, 25, grasps),
        ]
    )
    g = Grasps.from_params(params, np.ones(grasps, bool))
    return Sample(f"bench/{i:04d}", rgb, depth, g, object_id=f"o{i}", instance_mask=mask).complete()


def make_source(path: Path, samples: int, grasps: int) -> Path:
    with GraspWriter(path, SIZE, depth_kind="camera_z", sources=[{"kind": "bench"}]) as w:
        for i in range(samples):
            w.append(synthetic_sample(i, grasps))
    return path


def grow_lazy(path: Path, n: int) -> Path:
    """Repeat the samples of a lazy file in place until it holds n (ids made unique): a big index over the
    same bases, written in seconds where expanding that many crops would take minutes."""
    with h5py.File(path, "a") as h5:
        m = h5["samples/id"].shape[0]
        copies = -(-n // m)
        for name, ds in h5["samples"].items():
            values = ds.asstr()[:] if name == "id" else ds[:]
            grown = np.concatenate([values] * copies)[:n]
            if name == "id":
                grown = np.array([f"{v}/c{k // m}" for k, v in enumerate(grown)], dtype=object)
            _replace(ds, grown)
        for name in ("lazy/base", "lazy/matrix"):
            _replace(h5[name], np.concatenate([h5[name][:]] * copies)[:n])
        offsets = h5["grasps/offsets"][:]
        step = int(offsets[-1])
        grown = np.concatenate([offsets[:-1] + k * step for k in range(copies)] + [[copies * step]])[: n + 1]
        _replace(h5["grasps/offsets"], grown)
        for name, ds in h5["grasps"].items():
            if name != "offsets":
                _replace(ds, np.concatenate([ds[:]] * copies)[: grown[n]])
    return path


def _replace(ds: h5py.Dataset, values: np.ndarray) -> None:
    ds.resize(len(values), axis=0)
    ds[:] = values.astype(object) if h5py.check_string_dtype(ds.dtype) and values.dtype != object else values


def rss_mb() -> tuple[float, float]:
    """This process's resident memory and its peak so far, MB (Linux /proc)."""
    fields = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
    return int(fields["VmRSS"].split()[0]) / 1e3, int(fields["VmHWM"].split()[0]) / 1e3


def ablate_rows(path: str | Path) -> list[dict]:
    """The (data, method, correct, scored) of every row of a `grasp-eval ablate` run's ablate.json."""
    with open(path, encoding="utf-8") as f:
        return [{k: r[k] for k in ("data", "method", "correct", "scored")} for r in json.load(f)]


def row_of(rows: list[dict], data: str, method: str) -> dict | None:
    """The scored row of `method` on the data file named `data` (None where it did not run)."""
    return next((r for r in rows if r["data"] == data and r["method"] == method), None)
