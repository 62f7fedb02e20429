"""What a report draws and where it runs the bundles it re-runs."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Options:
    samples: int = 3  # best and worst samples drawn per rect run on simulated data, each
    ynet_grasps: int = 48  # positive grasps whose rotated crops measure Y-Net's error per angle bin
    device: str = "cpu"  # torch device of the re-run bundles
    progress: bool = True  # tqdm bars for the slower steps
    real_rows: int = 6  # samples drawn per run on real images (Cornell, Jacquard): a third the worst
