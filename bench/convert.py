"""Converter throughput on the real samples, one worker, next to the decode floor measured in the same run.

The decode floor is the time to only read and decode the same image files (RGB PNG, depth TIFF, masks).
Target: one-worker conversion at >= 0.6x the decode floor. Run: .venv/bin/python bench/convert.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import cv2
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REALDATA, best_of, report

from graspdata.commands.convert import converter_modules
from graspdata.convert.engine import ConvertOptions

CASES = {
    "cornell": ("cornell", ["*r.png", "*d.tiff"]),
    "jacquard": ("jacquard", ["*_RGB.png", "*_perfect_depth.tiff", "*_mask.png"]),
}


def decode_all(files: list[Path]) -> None:
    for f in files:
        if f.suffix == ".tiff":
            tifffile.imread(f)
        else:
            cv2.imread(str(f), cv2.IMREAD_UNCHANGED)


def main() -> int:
    if not REALDATA.is_dir():
        print(f"no real data at {REALDATA}; nothing to measure")
        return 0
    ok = True
    converters = converter_modules()
    options = ConvertOptions(workers=1, progress=False)
    for kind, (folder, patterns) in CASES.items():
        src = REALDATA / folder
        files = sorted(f for p in patterns for f in src.rglob(p))
        n = len(list(src.rglob(patterns[0])))
        floor = best_of(lambda files=files: decode_all(files))
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "out.h5"
            seconds = best_of(lambda src=src, out=out, kind=kind: converters[kind].convert(src, out, options))
        ok &= report(f"{kind} convert (1 worker)", n / seconds, "decode floor", n / floor, "samples/s", 0.6)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
