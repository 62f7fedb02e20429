"""`graspdata expand FILE --scheme {scene-5deg,ynet-1deg} -o OUT.h5`: the paper's rotation schemes."""

from __future__ import annotations

import argparse
from pathlib import Path

from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import SCHEMES, expand
from graspdata.format import COMPRESSIONS
from graspdata.labels import QUALITY_MODES


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "expand",
        help="grow a unified file by rotation (scene every 5 deg, Y-Net crops every 1 deg)",
        description="Rotate every sample (scene-5deg) or every grasp's crop (ynet-1deg) into a new unified file.",
    )
    parser.add_argument("file", type=Path, help="unified .h5 file to expand")
    parser.add_argument("--scheme", choices=SCHEMES, required=True, help="rotation scheme")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output .h5 file")
    parser.add_argument("--step", type=float, default=None, help="degrees between rotations (5 or 1)")
    parser.add_argument("--lazy", action="store_true", help="store base images + rotation index only")
    scene = parser.add_argument_group("scene-5deg")
    scene.add_argument("--center-crop", type=int, metavar="S", help="S x S crop centred on the objects first")
    scene.add_argument("--size", type=int, nargs=2, metavar=("H", "W"), help="resample the output to H x W")
    ynet = parser.add_argument_group("ynet-1deg")
    ynet.add_argument("--crop-size", type=int, default=112, metavar="S", help="crop side in pixels (112)")
    ynet.add_argument(
        "--crop-margin",
        type=float,
        default=1.0,
        help="crop side / rectangle diagonal (1.0: touches the corners)",
    )
    ynet.add_argument("--positive-only", action="store_true", help="crop positive grasps only (the paper's)")
    parser.add_argument("--quality-mode", choices=QUALITY_MODES, help="label drawing (default: the source's)")
    parser.add_argument(
        "--compression", choices=COMPRESSIONS, default="auto", help="HDF5 filters (docs/FORMAT.md)"
    )
    parser.add_argument("--limit", type=int, default=None, help="expand only the first N source samples")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    options = ExpandOptions(
        scheme=args.scheme,
        step=args.step,
        center_crop=args.center_crop,
        size=tuple(args.size) if args.size else None,
        crop_size=args.crop_size,
        crop_margin=args.crop_margin,
        positive_only=args.positive_only,
        lazy=args.lazy,
        quality_mode=args.quality_mode,
        compression=args.compression,
        limit=args.limit,
        progress=not args.quiet,
    )
    print(expand(args.file, args.output, options).summary())
    return 0
