"""`grasp-eval detector-ap --model BUNDLE --data FILE ... [--split NAME/PART] [--proposals N] [-o FILE.json]
[--json]`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from evaluate.cliargs import proposal_count
from evaluate.detector_ap import detector_ap
from evaluate.report.detector_ap import table
from graspdata.atomic import write_text


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "detector-ap",
        help="the detector's box and mask AP, in all and per scene kind (occluded apart), and the objects it "
        "matches (whole and split visible parts apart)",
    )
    parser.add_argument("--model", type=Path, required=True, help="cascade bundle directory")
    parser.add_argument("--data", type=Path, nargs="+", required=True, help="unified .h5 files with masks")
    parser.add_argument(
        "--split", default="", metavar="NAME/PART", help="the part to score (default: every sample)"
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--proposals",
        type=proposal_count,
        default=0,
        help="region proposals kept per image, as the cascade's option (default 0: the bundle's own)",
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("-o", "--output", type=Path, help="also write the result as JSON to this file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    result = detector_ap(
        args.model, args.data, split=args.split, device=args.device, proposals=args.proposals
    )
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_text(args.output, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2) if args.json else "\n".join(table(result)))
    return 0
