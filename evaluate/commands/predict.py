"""`grasp-eval predict --model BUNDLE --data FILE [--split NAME/PART] [--top K] -o PRED.h5`."""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluate.cliargs import add_model, cascade_options
from evaluate.models import load_predictor
from evaluate.predict import predict
from graspdata.format import GraspFile


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("predict", help="run a bundle over a unified file and write its ranked grasps")
    add_model(parser)
    parser.add_argument("--data", type=Path, required=True, help="unified .h5 file")
    parser.add_argument("--split", default="", metavar="NAME/PART", help="only the samples of this part")
    parser.add_argument("--top", type=int, default=5, help="grasps kept per sample (default 5)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="predictions file to write")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    predictor = load_predictor(args.model, cascade_options(args), args.device)
    with GraspFile(args.data) as data:
        out = predict(predictor, args.model, data, args.output, args.split, args.top, not args.quiet)
    print(f"wrote {out}")
    return 0
