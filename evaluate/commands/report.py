"""`grasp-eval report RUN_DIR... -o REPORT_DIR`: report.md with the runs' tables and PNG figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluate.report import headline, write_report
from evaluate.report.options import Options


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("report", help="report.md with the tables and figures of training/eval runs")
    parser.add_argument(
        "runs",
        type=Path,
        nargs="+",
        metavar="RUN",
        help="training, rect, ablate, crossval or sim run directories; speed or sim JSON files",
    )
    parser.add_argument("-o", "--output", type=Path, required=True, help="report directory to write")
    parser.add_argument(
        "--samples", type=int, default=3, help="best and worst samples drawn per rect run on simulated data"
    )
    parser.add_argument(
        "--real-rows",
        type=int,
        default=6,
        help="samples drawn per run on real images (Cornell, Jacquard), a third of them the worst",
    )
    parser.add_argument(
        "--ynet-grasps", type=int, default=48, help="positive grasps for Y-Net's error per angle bin"
    )
    parser.add_argument("--device", default="cpu", help="torch device for re-running bundles")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    options = Options(args.samples, args.ynet_grasps, args.device, not args.quiet, args.real_rows)
    path = write_report(args.runs, args.output, options)
    print(headline(args.runs))
    print(f"\nwrote {path}")
    return 0
