"""The `grasp-train` command line: train a network, list and show presets, bundle trained runs.

    grasp-train NET (--preset NAME | --config FILE.yaml) [--set key=value ...] [--data FILE_OR_NAME ...]
                [--split NAME] [--out DIR] [--resume RUN_DIR] [--device cpu|cuda|auto]
    grasp-train presets
    grasp-train show-config NET --preset NAME [--set key=value ...]
    grasp-train bundle --detector RUN --ynet RUN --qnet RUN -o MODEL_DIR
    grasp-train bundle --generative RUN -o MODEL_DIR
    grasp-train score --model MODEL_DIR [--net NAME,...] --data FILE ... [--split NAME/PART] [-o SCORE.json]

`torchrun --nproc_per_node N -m train NET ...` runs the same command data-parallel (docs/train.md).
"""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path

import yaml

from graspdata import __version__
from graspdata.commandline import run
from train.bundle import register as register_bundle
from train.config import RunConfig, load_file, load_preset, parse_sets, preset_names
from train.score import register as register_score
from train.tasks import NETS, configured

RESUME_KEYS = ("steps", "workers", "early_stop", "device", "threads")  # keys --set may change on --resume


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="grasp-train", description="Train the cascade's networks and peers."
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for net in NETS:
        p = sub.add_parser(net, help=f"train the {net} network")
        _config_args(p)
        p.add_argument(
            "--data", nargs="+", metavar="FILE_OR_NAME", help="unified files or datasets.yaml names"
        )
        p.add_argument("--split", help="split to train on: NAME (train/val/test parts) or NAME/foldI")
        p.add_argument("--out", type=Path, help="run directory (default runs/NET-YYYYmmdd-HHMMSS)")
        p.add_argument(
            "--resume", type=Path, metavar="RUN_DIR", help="continue a run from its last checkpoint"
        )
        p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="overrides the config's device")
        p.set_defaults(func=_train, net=net)
    sub.add_parser("presets", help="list the shipped presets").set_defaults(func=_presets)
    show = sub.add_parser("show-config", help="print a network's resolved config as YAML")
    show.add_argument("net", choices=list(NETS))
    _config_args(show)
    show.set_defaults(func=_show)
    register_bundle(sub)
    register_score(sub)
    return parser


def _config_args(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--preset", help=f"a shipped preset ({', '.join(preset_names())})")
    group.add_argument("--config", type=Path, help="a YAML file of keys (flat, or one section per network)")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE", help="override keys")


def resolve(net: str, args: argparse.Namespace) -> tuple[RunConfig, str]:
    """The checked config of `net` from defaults, the preset or file, the flags and --set; and its origin."""
    sections: dict = {}
    origin = "defaults"
    if args.preset:
        sections, origin = load_preset(args.preset), f"preset {args.preset}"
    elif args.config:
        sections, origin = load_file(args.config), f"config {args.config}"
    values = {key: getattr(args, key) for key in ("data", "split", "device") if getattr(args, key, None)}
    return configured(net, sections, {**values, **parse_sets(args.set)}), origin


def _presets(args: argparse.Namespace) -> int:
    for name in preset_names():
        nets = ", ".join(load_preset(name))
        print(f"{name}: {nets}")
    return 0


def _show(args: argparse.Namespace) -> int:
    config, origin = resolve(args.net, args)
    print(f"# {args.net}, from {origin}")
    print(yaml.safe_dump(config.to_dict(), sort_keys=False), end="")
    return 0


def _train(args: argparse.Namespace) -> int:
    from train.launch import train

    if args.resume:
        return train(args.net, None, None, args.resume, parse_sets(args.set), RESUME_KEYS)
    config, origin = resolve(args.net, args)
    out = args.out or Path("runs") / f"{args.net}-{datetime.now():%Y%m%d-%H%M%S}"
    return train(args.net, config, origin, out)


def main(argv: list[str] | None = None) -> int:
    """Run one command; user errors print one line and return a non-zero exit code."""
    return run("grasp-train", build_parser, argv)
