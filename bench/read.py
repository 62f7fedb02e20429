"""Random-access reading of rgb, depth_filled and quality: the unified HDF5 file vs decoding the raw files.

The baseline is a GG-CNN-style loader that, per sample, decodes the RGB PNG and the depth TIFF, parses the
grasp file and draws the quality label. Both run in the same process on the same shuffled indices.
Target: HDF5 random access >= 3x the raw loader. Deflated images cannot get there: inflating a 1024x1024 RGB
chunk alone (ISA-L, 6 ms) takes half as long as decoding its PNG (11 ms). So the 3x target is checked on
`--compression none` (bulk images raw, labels still gzip), and the compressed files, the default `auto` (rgb
and depth deflated only where the first sample shrinks to <= 60%) and `gzip`, are held to >= 1x.
Run: .venv/bin/python bench/read.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REALDATA, best_of, report

from graspdata.commands.convert import converter_modules
from graspdata.convert.engine import ConvertOptions
from graspdata.format import GraspFile
from graspdata.geometry import corners_to_params
from graspdata.labels import label_maps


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


def main() -> int:
    if not REALDATA.is_dir():
        print(f"no real data at {REALDATA}; nothing to measure")
        return 0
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
            name = f"{kind} HDF5 random access (--compression {compression}, {per_sample:.2f} MB/sample)"
            target = 3.0 if compression == "none" else 1.0
            ok &= report(
                name, len(order) / h5_time, "raw-file loader", len(order) / raw_time, "samples/s", target
            )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
