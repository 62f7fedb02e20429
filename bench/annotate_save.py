"""Annotator save time on a Cornell-sized file, next to two baselines measured in the same run.

The file: the real Cornell samples (RGB 480x640, GG-CNN depth, rectangles) repeated to 885 samples, the full
dataset's size (synthetic images when ../shared/realdata is missing). Baselines: `shutil.copyfile` of the
file (the floor for any save that writes a complete new file) and a naive rewrite that decompresses and
recompresses every dataset. Target: a save of one edited sample at >= 0.5x the speed of the plain copy.
Run: .venv/bin/python bench/annotate_save.py [N_SAMPLES]
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import cv2
import h5py
import numpy as np
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REALDATA, best_of, report

from annotate.model import Annotations, Create, Grasp
from annotate.store import Store
from graspdata.format import GraspWriter
from graspdata.sample import Grasps, Sample


def real_images() -> list[tuple[np.ndarray, np.ndarray, Grasps]]:
    out = []
    for rgb_path in sorted((REALDATA / "cornell" / "01").glob("pcd*r.png")):
        stem = rgb_path.name[:-5]
        rgb = cv2.cvtColor(cv2.imread(str(rgb_path)), cv2.COLOR_BGR2RGB)
        depth = tifffile.imread(rgb_path.with_name(f"{stem}d.tiff")).astype(np.float32)
        corners, positive = [], []
        for suffix, sign in (("cpos", True), ("cneg", False)):
            values = np.loadtxt(rgb_path.with_name(f"{stem}{suffix}.txt")).reshape(-1, 4, 2)
            keep = np.isfinite(values).all(axis=(1, 2))
            corners.append(values[keep])
            positive += [sign] * int(keep.sum())
        out.append((rgb, depth, Grasps.from_corners(np.concatenate(corners), np.array(positive))))
    return out


def synthetic_images() -> list[tuple[np.ndarray, np.ndarray, Grasps]]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(4):
        rgb = cv2.GaussianBlur(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8), (9, 9), 3)
        depth = (0.6 + 0.05 * cv2.GaussianBlur(rng.random((480, 640)), (31, 31), 10)).astype(np.float32)
        params = np.column_stack([rng.uniform(200, 440, 8), rng.uniform(150, 330, 8), rng.uniform(0, 3, 8),
                                  rng.uniform(30, 80, 8), rng.uniform(10, 25, 8)])  # fmt: skip
        out.append((rgb, depth, Grasps.from_params(params, np.arange(8) < 5)))
    return out


def build(path: Path, n: int) -> str:
    images = real_images() if REALDATA.is_dir() else synthetic_images()
    with GraspWriter(path, (480, 640), depth_kind="range") as writer:
        for i in range(n):
            rgb, depth, grasps = images[i % len(images)]
            writer.append(Sample(f"cornell/{i:04d}", rgb, depth, grasps, object_id=str(i % 244)).complete())
    return "real Cornell images" if REALDATA.is_dir() else "synthetic images"


def naive_rewrite(src: Path, dst: Path) -> None:
    """Read every dataset into memory and write it again with the same filters."""
    with h5py.File(src, "r") as a, h5py.File(dst, "w") as b:
        b.attrs.update(dict(a.attrs))

        def copy(name: str, obj) -> None:
            if isinstance(obj, h5py.Dataset):
                b.create_dataset(name, data=obj[()], chunks=obj.chunks, maxshape=obj.maxshape, dtype=obj.dtype,
                                 compression=obj.compression, compression_opts=obj.compression_opts,
                                 shuffle=obj.shuffle)  # fmt: skip

        a.visititems(copy)


def save_with_edits(path: Path, samples: int) -> float:
    store = Store(path)
    model = Annotations(store)
    for i in range(samples):
        model.apply(i, Create(Grasp.make(320, 240, 0.5, 60, 20)))
    seconds = store.save(model.snapshot()).seconds
    store.close()
    return seconds


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 885
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cornell.h5"
        start = time.perf_counter()
        kind = build(path, n)
        size = path.stat().st_size
        print(f"file: {n} samples of {kind}, {size / 1e6:.0f} MB ({size / n / 1e3:.0f} kB/sample), "
              f"built in {time.perf_counter() - start:.0f} s")  # fmt: skip
        copy = best_of(lambda: shutil.copyfile(path, Path(tmp) / "copy.h5"))
        naive = best_of(lambda: naive_rewrite(path, Path(tmp) / "naive.h5"), repeats=1)
        one = min(save_with_edits(path, 1) for _ in range(3))
        many = save_with_edits(path, 50)
    print(f"copyfile {copy:.2f} s | naive rewrite {naive:.2f} s | save, 1 edited {one:.2f} s | "
          f"save, 50 edited {many:.2f} s")  # fmt: skip
    ok = report("save, 1 edited sample", 1 / one, "copyfile", 1 / copy, "saves/s", target=0.5)
    report("save, 1 edited sample", 1 / one, "naive rewrite", 1 / naive, "saves/s", target=1.0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
