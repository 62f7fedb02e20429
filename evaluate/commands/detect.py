"""`grasp-eval detect --model BUNDLE --rgb X.png --depth D.tiff|.npy|.png [--K fx,fy,cx,cy] -o OUT`.

A bundle on a user's own image without converting anything: OUT/grasps.json (the ranked grasps) and
OUT/overlay.png (the picked grasp, its candidates, the Q map and the height channel). evaluate.detect.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluate.detect import DEPTH_KINDS, load, run_bundle, write_outputs
from evaluate.models import warn_training
from train.bundle import Bundle


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("detect", help="grasps on your own RGB-D image: JSON and an overlay PNG")
    p.add_argument("--model", type=Path, required=True, help="cascade or peer bundle (grasp-train bundle)")
    p.add_argument("--rgb", type=Path, required=True, help="colour image (PNG, JPEG, ...)")
    p.add_argument(
        "--depth", type=Path, required=True, help="depth: float TIFF/.npy in m, or 16-bit PNG/TIFF"
    )
    p.add_argument("--K", default=None, metavar="FX,FY,CX,CY", help="camera intrinsics in pixels (optional)")
    p.add_argument("--depth-kind", choices=DEPTH_KINDS, default="camera_z",
                   help="camera_z (along the optical axis, default) or range (distance from a point)")  # fmt: skip
    p.add_argument("--depth-scale", type=float, default=0.001, help="metres per unit of integer depth (mm)")
    p.add_argument("--top", type=int, default=5, help="how many grasps to keep (default 5)")
    p.add_argument("--device", default="cpu")
    p.add_argument("-o", "--output", type=Path, required=True, help="folder to create")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    bundle = Bundle(args.model)
    warn_training(bundle)
    image = load(args.rgb, args.depth, args.K, args.depth_kind, args.depth_scale)
    found = run_bundle(bundle, image, args.top, args.device)
    about = {"model": str(args.model), "rgb": str(args.rgb), "depth": str(args.depth)}
    write_outputs(args.output, found, image, about)
    best = found.grasps[0] if found.grasps else None
    picked = "no grasp found" if best is None else (
        f"best grasp at ({best.u:.1f}, {best.v:.1f}), {best.theta * 57.29578:.0f} deg, opening {best.opening:.0f} px"
    )  # fmt: skip
    print(f"{picked}; wrote {args.output}/grasps.json and overlay.png")
    return 0
