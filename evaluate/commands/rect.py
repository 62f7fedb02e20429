"""`grasp-eval rect --model BUNDLE --data FILE [--split NAME/PART] -o RUN_DIR`: predict, then score.

The run directory keeps the predictions (predictions.h5) and the summary (score.json), so the numbers can be
re-scored later (for example with --legacy-iou) without running the model again.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path
from typing import Any

from evaluate.cliargs import add_model, cascade_options
from evaluate.commands.score import table
from evaluate.models import Predictor, load_predictor
from evaluate.predict import predict
from evaluate.rectmetric import score_files
from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("rect", help="predict and score the rectangle metric in one run directory")
    add_model(parser)
    parser.add_argument("--data", type=Path, required=True, help="unified .h5 file")
    parser.add_argument("--split", default="", metavar="NAME/PART", help="only the samples of this part")
    parser.add_argument("--top", type=int, default=1, help="a hit if any of the first K is correct")
    parser.add_argument(
        "--legacy-iou", action="store_true", help="rasterised IoU, as published numbers count it"
    )
    parser.add_argument("-o", "--output", type=Path, required=True, help="run directory to create")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.output.exists() and any(args.output.iterdir()):
        raise GraspDataError("already holds files; choose another -o", args.output)
    predictor = load_predictor(args.model, cascade_options(args), args.device)
    created = not args.output.exists()
    args.output.mkdir(parents=True, exist_ok=True)
    try:
        summary = _predict_and_score(predictor, args)
    except BaseException:  # a failure (a bad split, Ctrl-C) leaves no run directory behind
        if created:
            shutil.rmtree(args.output, ignore_errors=True)
        raise
    print(json.dumps(summary, indent=2) if args.json else table(summary))
    return 0


def _predict_and_score(predictor: Predictor, args: argparse.Namespace) -> dict[str, Any]:
    """predictions.h5 and score.json in the run directory; the summary."""
    pred = args.output / "predictions.h5"
    with GraspFile(args.data) as data:
        predict(predictor, args.model, data, pred, args.split, max(args.top, 5), not args.quiet)
    iou = "legacy" if args.legacy_iou else "exact"
    summary = score_files(pred, args.data, split=args.split or None, iou=iou, top=args.top)
    write_text(args.output / "score.json", json.dumps(summary, indent=2) + "\n")
    return summary
