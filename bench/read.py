"""Random-access reading of rgb, depth_filled and quality: the unified HDF5 file vs decoding the raw files.

The baseline is a GG-CNN-style loader that, per sample, decodes the RGB PNG and the depth TIFF, parses the
grasp file and draws the quality label. Both run in the same process on the same shuffled indices.
Target: HDF5 random access >= 3x the raw loader. Deflated images cannot get there: inflating a 1024x1024 RGB
chunk alone (ISA-L, 6 ms) takes half as long as decoding its PNG (11 ms). So the 3x target is checked on
`--compression none` (bulk images raw, labels still gzip), and the compressed files, the default `auto` (rgb
and depth deflated only where the first sample shrinks to <= 60%) and `gzip`, are held to >= 1x.

It also prints, in the same run:
- `GraspFile.grasps(i)` per call, random order, next to the former implementation (each call reopened
  the /grasps datasets and re-inflated a 4,096-row chunk of each), on the converted files and on a big table;
- the resident memory of one DataLoader-style worker process reading random Y-Net crops of a lazy file of
  about 1M crops (a synthetic file: 56 images x 5 grasps x 180 rotations expanded --lazy, its index then
  repeated 20 times over the same bases; building it takes about a minute), next to the same worker on the
  50k-crop file before the repeat and to the per-sample table the former lazy reader loaded into every worker.
Run: .venv/bin/python bench/read.py [--skip-memory]
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REALDATA, best_of, grow_lazy, make_source, report, rss_mb

from graspdata.commands.convert import converter_modules
from graspdata.convert.engine import ConvertOptions
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.format import GraspFile
from graspdata.geometry import corners_to_params
from graspdata.imagecache import IMAGE_CACHE_BYTES
from graspdata.labels import label_maps
from graspdata.rowcache import ROW_CACHE_BYTES
from graspdata.sample import _GRASP_FIELDS, Grasps

CROP_FIELDS = ("rgb", "depth_filled", "quality", "angle", "width")
WORKER_READS = 3000
ROW_MB, IMAGE_MB = ROW_CACHE_BYTES >> 20, IMAGE_CACHE_BYTES >> 20


def raw_cornell(stem: Path) -> None:
    rgb = cv2.cvtColor(cv2.imread(f"{stem}r.png"), cv2.COLOR_BGR2RGB)
    depth = tifffile.imread(f"{stem}d.tiff")
    corners = pd.read_csv(f"{stem}cpos.txt", sep=r"\s+", header=None).to_numpy().reshape(-1, 4, 2)
    params = corners_to_params(corners)
    label_maps(params, np.ones(len(params), bool), depth.shape)
    return rgb


def raw_jacquard(stem: Path) -> None:
    rgb = cv2.cvtColor(cv2.imread(f"{stem}_RGB.png"), cv2.COLOR_BGR2RGB)
    depth = tifffile.imread(f"{stem}_perfect_depth.tiff")
    rows = pd.read_csv(f"{stem}_grasps.txt", sep=";", header=None).to_numpy(np.float64)
    params = np.column_stack(
        [rows[:, 0], rows[:, 1], np.deg2rad(-rows[:, 2]) % np.pi, rows[:, 3], rows[:, 4]]
    )
    label_maps(params, np.ones(len(params), bool), depth.shape)
    return rgb


CASES = {
    "cornell": ("pcd[0-9]*r.png", lambda p: Path(str(p)[: -len("r.png")]), raw_cornell),
    "jacquard": ("*_RGB.png", lambda p: Path(str(p)[: -len("_RGB.png")]), raw_jacquard),
}


def grasps_before(f: GraspFile, i: int) -> Grasps:
    """GraspFile.grasps as it was: every call opens the datasets again, so HDF5 re-inflates their chunks."""
    lo, hi = f.h5["grasps/offsets"][i : i + 2]
    group = f.h5["grasps"]
    return Grasps(*(group[name][lo:hi] for name in _GRASP_FIELDS))


def grasps_cost(path: Path, label: str, calls: int = 2000) -> None:
    """Microseconds per grasps(i) in a random order, before and after, with their ratio."""
    with GraspFile(path) as f:
        order = np.random.default_rng(2).integers(0, len(f), calls).tolist()
        before = best_of(lambda: [grasps_before(f, i) for i in order]) / calls * 1e6
        after = best_of(lambda: [f.grasps(i) for i in order]) / calls * 1e6
        table = f.h5["grasps/params"].shape[0]
    print(
        f"grasps(i), {label} ({table:,} grasps): {after:.1f} us/call  |  before: {before:.1f} us/call  |  "
        f"{before / after:.0f}x faster"
    )


def real_data() -> bool:
    ok = True
    rng = np.random.default_rng(0)
    converters = converter_modules()
    for kind, (pattern, stem_of, raw) in CASES.items():
        stems = [stem_of(p) for p in sorted((REALDATA / kind).rglob(pattern))]
        order = rng.permutation(len(stems)).tolist() * 3
        raw_time = best_of(lambda stems=stems, order=order, raw=raw: [raw(stems[i]) for i in order])
        for compression in ("auto", "gzip", "none"):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / f"{kind}.h5"
                options = ConvertOptions(workers=1, progress=False, compression=compression)
                converters[kind].convert(REALDATA / kind, out, options)
                with GraspFile(out) as f:
                    h5_time = best_of(lambda f=f, order=order: [f.read(i) for i in order])
                    per_sample = out.stat().st_size / len(f) / 1e6
                if compression == "auto":
                    grasps_cost(out, kind)
            name = f"{kind} HDF5 random access (--compression {compression}, {per_sample:.2f} MB/sample)"
            target = 3.0 if compression == "none" else 1.0
            ok &= report(
                name, len(order) / h5_time, "raw-file loader", len(order) / raw_time, "samples/s", target
            )
    return ok


def worker(path: str, reads: int, queue) -> None:
    """A fresh (spawned) process reading random crops, as a DataLoader worker does; reports its memory."""
    start = rss_mb()[0]
    f = GraspFile(path)
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    for i in rng.integers(0, len(f), reads).tolist():
        f.read(i, CROP_FIELDS)
    rate = reads / (time.perf_counter() - t0)
    queue.put((start, *rss_mb(), rate))


def worker_memory(path: Path) -> tuple[float, float, float, float]:
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    process = ctx.Process(target=worker, args=(str(path), WORKER_READS, queue))
    process.start()
    result = queue.get()
    process.join()
    return result


def former_index_mb(path: Path) -> float:
    """What the former LazyView read into every worker: the base index, maps, offsets, params, positive flags."""
    with GraspFile(path) as f:
        names = ("lazy/base", "lazy/matrix", "grasps/offsets", "grasps/params", "grasps/positive")
        return sum(f.h5[name].size * f.h5[name].dtype.itemsize for name in names) / 1e6


def lazy_memory() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        src = make_source(tmp / "src.h5", 56, 5)
        lazy = tmp / "lazy.h5"
        expand(src, lazy, ExpandOptions("ynet-1deg", lazy=True, progress=False))
        small = worker_memory(lazy)
        with GraspFile(lazy) as f:
            n_small = len(f)
        grow_lazy(lazy, 20 * n_small)
        print(f"built the lazy files in {time.perf_counter() - t0:.0f} s")
        big = worker_memory(lazy)
        grasps_cost(lazy, "lazy file of 1M crops")
        for n, (start, rss, peak, rate) in ((n_small, small), (20 * n_small, big)):
            print(
                f"worker reading {WORKER_READS} random crops of a lazy file of {n:,} crops: resident "
                f"{rss:.0f} MB (peak {peak:.0f} MB; {start:.0f} MB after start-up and imports), {rate:.0f} crops/s"
            )
        print(
            f"the former lazy reader loaded {former_index_mb(lazy):.0f} MB of per-sample tables into every "
            f"worker of the 1M-crop file; now each worker holds at most {ROW_MB} MB of table rows and "
            f"{IMAGE_MB} MB of decoded base tiles per file, whatever the number of crops"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-memory", action="store_true", help="skip the 1M-crop lazy-file measurement")
    args = parser.parse_args()
    ok = True
    if REALDATA.is_dir():
        ok = real_data()
    else:
        print(f"no real data at {REALDATA}; random access against raw files not measured")
    with tempfile.TemporaryDirectory() as tmp:
        grasps_cost(make_source(Path(tmp) / "plain.h5", 60, 40), "synthetic file")
    if not args.skip_memory:
        lazy_memory()
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
