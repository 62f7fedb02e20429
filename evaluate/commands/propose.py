"""`grasp-eval propose --model BUNDLE --data FILE.h5 [--top K]`: sample indices on stdin, JSON lines out.

What `grasp-annotate --model` runs in the background (evaluate.propose; docs/annotate.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from evaluate.cliargs import add_model, cascade_options
from evaluate.models import load_predictor
from evaluate.propose import header, serve
from graspdata.format import GraspFile
from train.bundle import Bundle


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "propose", help="a bundle's ranked grasps per sample index read on stdin, as JSON lines"
    )
    add_model(parser)
    parser.add_argument("--data", type=Path, required=True, help="unified .h5 file")
    parser.add_argument("--top", type=int, default=5, help="grasps proposed per sample (default 5)")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (default: torch's choice)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    model_id = Bundle(args.model).content_id()
    predictor = load_predictor(args.model, cascade_options(args), args.device)
    with GraspFile(args.data) as data:
        serve(
            predictor,
            data,
            sys.stdin,
            sys.stdout,
            header(model_id, str(args.model), data, args.top, predictor.options),
            args.top,
        )
    return 0
