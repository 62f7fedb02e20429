"""Command-line arguments several grasp-eval commands share: the model, the cascade's analysis options."""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluate.cascade import CascadeOptions


def add_model(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, required=True, help="bundle directory (grasp-train bundle)")
    parser.add_argument("--device", default="cpu", help="cpu or cuda (default cpu)")
    add_cascade_options(parser)


def add_cascade_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("cascade analysis options (docs/evaluate.md)")
    g.add_argument(
        "--detector", choices=("model", "oracle"), default="model", help="oracle: true instance masks"
    )
    g.add_argument(
        "--point", choices=("qnet", "centre"), default="qnet", help="centre: the rectangle's centre"
    )
    g.add_argument(
        "--angle", choices=("ynet", "sampling"), default="ynet", help="sampling: one pass per angle"
    )
    g.add_argument(
        "--order", choices=("point-first", "object-crop"), default="point-first",
        help="object-crop: Y-Net sees the object's rectangle (the paper's order)",
    )  # fmt: skip
    g.add_argument("--score-threshold", type=float, default=0.5, help="detections below are dropped")
    g.add_argument("--fallback-score", type=float, default=0.0,
                   help="when no detection reaches the threshold, keep the best one scoring at least this (0: none)")  # fmt: skip


def cascade_options(args: argparse.Namespace) -> CascadeOptions:
    return CascadeOptions(
        detector=args.detector,
        point=args.point,
        angle=args.angle,
        order=args.order,
        score_threshold=args.score_threshold,
        fallback_score=args.fallback_score,
    )
