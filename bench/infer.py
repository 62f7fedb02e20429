"""Inference speed: the cascade per stage against its sampling-evaluation baseline and the peer, same run.

Times the bundles `make demo` trains (demo/bundles/cascade and demo/bundles/ggcnn2), or the ones given, on
rendered scenes of the four kinds, and prints the ratios the paper reports (Y-Net 47 ms against 1,350 ms for
sampling evaluation: 29x; 21 frames/s on an RTX 2080 Ti).
"""

from __future__ import annotations

import argparse
import sys

import torch
from common import bundle_arguments

from evaluate.cli import build_parser  # imports torchvision before any EGL renderer is loaded
from evaluate.commands.speed import simulated_images, table
from evaluate.speed import measure


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    bundle_arguments(parser)
    parser.add_argument("--images", type=int, default=4)
    args = parser.parse_args()
    build_parser()
    if not (args.model / "bundle.json").is_file():
        print(f"bench/infer.py: no bundle at {args.model}; run `make demo` first (or pass --model)")
        return 0
    peers = [str(args.peer)] if (args.peer / "bundle.json").is_file() else []
    for threads in sorted({1, torch.get_num_threads()}):
        torch.set_num_threads(threads)
        images = simulated_images(args.images)
        result = measure(
            str(args.model), images, peers=peers, warmup=len(images), repeats=3, sampling_repeats=3
        )
        print(table(result))
        models = result["models"]
        if peers and "cascade" in models:
            peer = next(k for k in models if k not in ("cascade",) and "sampling" not in k)
            ratio = models[peer]["total"]["median_ms"] / models["cascade"]["total"]["median_ms"]
            print(f"  cascade frames/s against {peer}: {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
