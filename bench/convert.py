"""Converter throughput on the real samples, one worker, next to the decode floor measured in the same run.

The decode floor is the time to only read and decode the same image files (RGB PNG, depth TIFF, masks) with
the decoders the converters use (graspdata.convert.images); the floor with OpenCV + tifffile, which the
converters used before, is printed too. Each round times the floor and the conversion back to back, so both
see the same load on a shared machine; the ratio is printed per round (a range) and for the best times.
Then where a sample's milliseconds go, each stage timed alone on the same samples (best of 3): decode (the converter's
reading and parsing of the files), labels (the quality/angle/width maps), hole filling, encode (deflating the
image chunks as the file stores them) and write (HDF5 writes of the encoded chunks, grasps and close).
One worker overlaps decoding the next sample with the other stages of this one, so its time per sample can
be below the sum of the stages.

Target: one-worker conversion at >= 0.6x the decode floor. Run: .venv/bin/python bench/convert.py [--rounds R]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REALDATA

from graspdata.convert import cornell, jacquard
from graspdata.convert.engine import ConvertOptions
from graspdata.convert.images import decode_grey, decode_rgb, read_tiff
from graspdata.format import GraspWriter, compression_plan, encode_images
from graspdata.labels import fill_depth, label_maps

TARGET = 0.6
CASES = {  # kind: converter module, (rgb, depth, mask) file patterns, the converter's tasks
    "cornell": (
        cornell,
        ("*r.png", "*d.tiff", None),
        lambda src: cornell.tasks(src, "range", cornell.MAX_RMS, {}, None),
    ),
    "jacquard": (
        jacquard,
        ("*_RGB.png", "*_perfect_depth.tiff", "*_mask.png"),
        lambda src: [jacquard.Task(stem, "perfect") for stem in jacquard.find_stems(src)],
    ),
}


def timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def decode(files: dict[str, list[Path]]) -> None:
    """The floor: the converters' own decoders on every image file."""
    for path in files["rgb"]:
        decode_rgb(path.read_bytes())
    for path in files["depth"]:
        read_tiff(path)
    for path in files["mask"]:
        decode_grey(path.read_bytes())


def decode_before(files: dict[str, list[Path]]) -> None:
    """The floor as measured before: OpenCV for PNGs, tifffile for TIFFs."""
    for path in [*files["rgb"], *files["mask"]]:
        cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    for path in files["depth"]:
        tifffile.imread(path)


def convert(module, src: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        module.convert(src, Path(tmp) / "out.h5", ConvertOptions(workers=1, progress=False))


def stages(module, tasks: list) -> dict[str, float]:
    """Seconds of each stage over all samples, each stage run alone."""
    seconds = {}
    start = time.perf_counter()
    samples = [module.load(task).sample for task in tasks]
    seconds["decode"] = time.perf_counter() - start
    seconds["labels"] = timed(
        lambda: [label_maps(s.grasps.params, s.grasps.positive, s.size) for s in samples]
    )
    seconds["hole filling"] = timed(lambda: [fill_depth(s.depth) for s in samples])
    for sample in samples:
        sample.complete()
    plan = compression_plan("auto", samples[0])
    start = time.perf_counter()
    for sample in samples:
        sample.chunks = encode_images(sample, plan)
    seconds["encode"] = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        with GraspWriter(Path(tmp) / "o.h5", samples[0].size, depth_kind="camera_z") as writer:
            for sample in samples:
                writer.append(sample)
        seconds["write"] = time.perf_counter() - start
    return seconds


def measure(kind: str, rounds: int) -> bool:
    module, patterns, make_tasks = CASES[kind]
    src = REALDATA / kind
    files = {
        name: sorted(src.rglob(pattern)) if pattern else []
        for name, pattern in zip(("rgb", "depth", "mask"), patterns, strict=True)
    }
    n = len(files["rgb"])
    tasks = make_tasks(src)
    convert(module, src)  # warm the page cache and the imports
    floor, before, conversion, ratios = [], [], [], []
    for _ in range(rounds):
        floor.append(timed(lambda: decode(files)))
        before.append(timed(lambda: decode_before(files)))
        conversion.append(timed(lambda: convert(module, src)))
        ratios.append(floor[-1] / conversion[-1])
    breakdown = [stages(module, tasks) for _ in range(3)]
    best = min(floor) / min(conversion)
    verdict = "ok" if best >= TARGET else "BELOW TARGET"
    print(
        f"{kind} convert (1 worker): {n / min(conversion):.1f} samples/s  |  decode floor: "
        f"{n / min(floor):.1f} samples/s (OpenCV + tifffile: {n / min(before):.1f})  |  ratio {best:.2f}x "
        f"(rounds {min(ratios):.2f}-{max(ratios):.2f}x; target >= {TARGET}x) {verdict}"
    )
    ms = {name: 1000 * min(b[name] for b in breakdown) / n for name in breakdown[0]}
    parts = ", ".join(f"{name} {value:.1f}" for name, value in ms.items())
    print(
        f"  ms per sample: {parts}; sum {sum(ms.values()):.1f} | one worker {1000 * min(conversion) / n:.1f} "
        f"| floor {1000 * min(floor) / n:.1f}"
    )
    return best >= TARGET


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=8, help="floor/conversion rounds (default 8)")
    args = parser.parse_args()
    if not REALDATA.is_dir():
        print(f"no real data at {REALDATA}; nothing to measure")
        return 0
    ok = [measure(kind, args.rounds) for kind in CASES]
    return 0 if all(ok) else 1


if __name__ == "__main__":
    raise SystemExit(main())
