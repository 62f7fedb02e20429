"""Command-line arguments several grasp-eval commands share: the model, the cascade's analysis options."""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluate.cascade import PROPOSALS, CascadeOptions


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
    add_proposal_options(g)
    g.add_argument("--fallback-score", type=float, default=0.0,
                   help="when no detection reaches the threshold, keep the best one scoring at least this (0: none)")  # fmt: skip


def add_proposal_options(group) -> None:
    """`--proposals` and `--second-look`: the detector's region proposals (evaluate.cascade.CascadeOptions)."""
    group.add_argument("--proposals", type=proposal_count, default=0,
                       help="region proposals the detector keeps per image (default 0: the bundle's own)")  # fmt: skip
    group.add_argument("--second-look", type=proposal_count, default=PROPOSALS,
                       help=f"where those keep no object, look again with this many (default {PROPOSALS}; 0: never)")  # fmt: skip


def proposal_count(text: str) -> int:
    """`--proposals`, `--second-look`: a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, not {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, not {value}")
    return value


def cascade_options(args: argparse.Namespace) -> CascadeOptions:
    return CascadeOptions(
        detector=args.detector,
        point=args.point,
        angle=args.angle,
        order=args.order,
        score_threshold=args.score_threshold,
        fallback_score=args.fallback_score,
        proposals=args.proposals,
        second_look=args.second_look,
    )
