"""`grasp-eval calibrate [--poses N] [--noise PX] [--seed S] [--solver NAME] -o CALIB.json`: hand-eye in sim.

Solves AX = XB for the fixed camera's camera-to-base transform from an ArUco marker on the gripper, with every
solver OpenCV offers, prints each one's error against the simulator's truth and writes CALIB.json (the chosen
solver's 4x4 camera-to-world matrix, every solver's result, the views and the settings). docs/sim-eval.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from evaluate.calibration import SOLVERS, Settings, calibrate, table, write_calibration
from graspdata.errors import GraspDataError
from graspdata.sim.camera import CameraConfig
from graspdata.sim.world import RENDERERS


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "calibrate", help="hand-eye calibration in simulation: camera-to-base from a marker on the gripper"
    )
    parser.add_argument("--poses", type=int, default=20, help="gripper poses (views of the marker), >= 3")
    parser.add_argument("--noise", type=float, default=0.0, metavar="PX", help="corner noise std, pixels")
    parser.add_argument("--seed", type=int, default=0, help="draws the poses, the noise (and --jitter)")
    parser.add_argument(
        "--solver", choices=("auto", *SOLVERS), default="auto", help="whose result CALIB.json holds"
    )
    parser.add_argument("--jitter", action="store_true", help="a camera pose drawn from the seed")
    parser.add_argument(
        "--size", type=int, nargs=2, metavar=("H", "W"), default=(480, 640), help="image size"
    )
    parser.add_argument("--renderer", choices=RENDERERS, default="auto", help="EGL plugin or tiny renderer")
    parser.add_argument("-o", "--output", type=Path, required=True, help="CALIB.json to write")
    parser.add_argument("--json", action="store_true", help="print the solvers' errors as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.poses < 3:
        raise GraspDataError("--poses must be at least 3 (two motions with different rotation axes)")
    if not args.noise >= 0:
        raise GraspDataError("--noise must be a number of pixels >= 0")
    if min(args.size) < 16:
        raise GraspDataError("--size H W must both be at least 16")
    if not args.output.parent.is_dir():
        raise GraspDataError("cannot write the calibration (no such folder)", args.output)
    settings = Settings(
        poses=args.poses,
        noise=args.noise,
        seed=args.seed,
        solver=args.solver,
        camera=CameraConfig(width=args.size[1], height=args.size[0]),
        jitter=args.jitter,
        renderer=args.renderer,
    )
    result = calibrate(settings)
    write_calibration(args.output, result)
    if args.json:
        errors = {
            name: {k: row[k] for k in row if k != "camera_to_world"}
            for name, row in result["solvers"].items()
        }
        print(json.dumps({"solver": result["solver"], "solvers": errors}, indent=2))
    else:
        print(table(result))
        print(f"wrote {args.output}: camera-to-world of {result['solver']} from {args.poses} views")
    return 0
