"""`graspdata convert KIND SRC -o OUT.h5` and `graspdata convert --dataset NAME` (from datasets.yaml)."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
from pathlib import Path

from graspdata import convert as converters
from graspdata.convert.engine import ConvertOptions
from graspdata.format import COMPRESSIONS
from graspdata.labels import QUALITY_MODES


def converter_modules() -> dict[str, object]:
    """KIND -> converter module, for every module of graspdata.convert that declares a KIND."""
    found = {}
    for info in pkgutil.iter_modules(converters.__path__):
        module = importlib.import_module(f"graspdata.convert.{info.name}")
        if hasattr(module, "KIND"):
            found[module.KIND] = module
    return dict(sorted(found.items()))


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("src", type=Path, help="source folder")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output .h5 file")
    parser.add_argument("--workers", type=int, default=None, help="decoding processes (default: all cores)")
    parser.add_argument("--limit", type=int, default=None, help="convert only the first N samples")
    parser.add_argument(
        "--size", type=int, nargs=2, metavar=("H", "W"), default=None, help="resample to H x W"
    )
    parser.add_argument("--strict", action="store_true", help="make any skipped sample or rectangle fatal")
    parser.add_argument("--quality-mode", choices=QUALITY_MODES, default="full", help="quality label drawing")
    parser.add_argument("--compression", choices=COMPRESSIONS, default="gzip", help="HDF5 filter")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def options_from(args: argparse.Namespace) -> ConvertOptions:
    return ConvertOptions(
        workers=args.workers or os.cpu_count(),
        limit=args.limit,
        size=tuple(args.size) if args.size else None,
        strict=args.strict,
        quality_mode=args.quality_mode,
        compression=args.compression,
        progress=not args.quiet,
    )


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("convert", help="convert a dataset into the unified HDF5 format")
    kinds = parser.add_subparsers(dest="kind", metavar="KIND")
    for kind, module in converter_modules().items():
        kparser = kinds.add_parser(kind, help=module.__doc__.splitlines()[0])
        add_common_arguments(kparser)
        module.add_arguments(kparser)
        kparser.set_defaults(func=lambda args, m=module: _run(m, args))
    parser.set_defaults(func=_missing_kind)


_COMMON = {"src", "output", "workers", "limit", "size", "strict", "quality_mode", "compression", "quiet"}
_ARGPARSE = {"command", "kind", "func"}


def _run(module, args: argparse.Namespace) -> int:
    kind_options = {k: v for k, v in vars(args).items() if k not in _COMMON | _ARGPARSE}
    report = module.convert(args.src, args.output, options_from(args), **kind_options)
    print(report.summary())
    return 0


def _missing_kind(args: argparse.Namespace) -> int:
    raise SystemExit(
        "graspdata convert: give a KIND (" + ", ".join(converter_modules()) + ") or --dataset NAME"
    )
