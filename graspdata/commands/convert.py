"""`graspdata convert KIND SRC -o OUT.h5` and `graspdata convert --dataset NAME` (from datasets.yaml)."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
from pathlib import Path

from graspdata import convert as converters
from graspdata.convert.engine import ConvertOptions
from graspdata.errors import GraspDataError
from graspdata.format import COMPRESSIONS
from graspdata.labels import QUALITY_MODES
from graspdata.output import check_writable
from graspdata.registry import DEFAULT_REGISTRY, Dataset, get_dataset
from graspdata.splits import add_splits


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
    parser.add_argument(
        "--compression", choices=COMPRESSIONS, default="auto", help="HDF5 filters (docs/FORMAT.md)"
    )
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


def configure(parser: argparse.ArgumentParser, module) -> None:
    """Every flag of `graspdata convert KIND`: the common ones and the converter's own."""
    add_common_arguments(parser)
    module.add_arguments(parser)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("convert", help="convert a dataset into the unified HDF5 format")
    parser.add_argument("--dataset", metavar="NAME", help="convert a registry entry, then write its splits")
    parser.add_argument(
        "--registry", type=Path, default=DEFAULT_REGISTRY, help="registry file (default: ./datasets.yaml)"
    )
    override = parser.add_argument_group("overrides for --dataset")
    override.add_argument(
        "--workers", dest="dataset_workers", type=int, metavar="N", help="decoding processes"
    )
    override.add_argument("--limit", dest="dataset_limit", type=int, metavar="N", help="first N samples only")
    override.add_argument("--quiet", dest="dataset_quiet", action="store_true", help="no progress bar")
    override.add_argument("--root", dest="dataset_root", type=Path, metavar="DIR", help="the source folder")
    kinds = parser.add_subparsers(dest="kind", metavar="KIND")
    for kind, module in converter_modules().items():
        kparser = kinds.add_parser(kind, help=module.__doc__.splitlines()[0])
        configure(kparser, module)
        kparser.set_defaults(func=lambda args, m=module: _run(m, args))
    parser.set_defaults(func=_missing_kind)


_COMMON = {"src", "output", "workers", "limit", "size", "strict", "quality_mode", "compression", "quiet"}
_ARGPARSE = {
    "command",
    "kind",
    "func",
    "dataset",
    "registry",
    "dataset_workers",
    "dataset_limit",
    "dataset_quiet",
    "dataset_root",
}


def _kind_options(args: argparse.Namespace) -> dict:
    return {k: v for k, v in vars(args).items() if k not in _COMMON | _ARGPARSE}


def _run(module, args: argparse.Namespace) -> int:
    if args.dataset:
        raise GraspDataError("give either KIND SRC -o OUT [flags] or --dataset NAME, not both")
    _refuse_overrides(args)
    report = module.convert(args.src, args.output, options_from(args), **_kind_options(args))
    print(report.summary())
    return 0


def _overrides(args: argparse.Namespace) -> list[str]:
    """The command-line overrides of a registry entry, as converter flags."""
    flags = [] if args.dataset_workers is None else ["--workers", str(args.dataset_workers)]
    flags += [] if args.dataset_limit is None else ["--limit", str(args.dataset_limit)]
    return flags + (["--quiet"] if args.dataset_quiet else [])


def _refuse_overrides(args: argparse.Namespace) -> None:
    if _overrides(args) or args.dataset_root is not None:
        raise GraspDataError(
            "--workers, --limit, --quiet and --root before KIND apply to --dataset; with KIND, give SRC "
            "and put the flags after KIND"
        )


class _EntryParser(argparse.ArgumentParser):
    """The converter's own parser, raising instead of exiting, so a bad option names the registry entry."""

    def error(self, message: str):
        raise ValueError(message)


def entry_arguments(module, entry: Dataset, overrides: list[str]) -> argparse.Namespace:
    """Parse a registry entry (its options as flags) with the same parser as `graspdata convert KIND`."""
    parser = _EntryParser(prog=f"graspdata convert {entry.kind}", add_help=False)
    configure(parser, module)
    try:
        args = parser.parse_args([str(entry.path), "-o", str(entry.output), *entry.flags(), *overrides])
    except ValueError as exc:
        raise GraspDataError(f"datasets.{entry.name}.options: {exc}", entry.registry) from None
    base = entry.registry.absolute().parent
    for dest, value in vars(args).items():
        if isinstance(value, Path) and not value.is_absolute():
            setattr(args, dest, base / value)
    return args


def _run_dataset(args: argparse.Namespace) -> int:
    entry = get_dataset(args.registry, args.dataset)
    entry = entry if args.dataset_root is None else entry.with_path(args.dataset_root)
    modules = converter_modules()
    if entry.kind not in modules:
        raise GraspDataError(
            f"datasets.{entry.name}.kind: no converter {entry.kind!r} (available: {', '.join(modules)})",
            entry.registry,
        )
    module = modules[entry.kind]
    entry.check_source()
    kargs = entry_arguments(module, entry, _overrides(args))
    out = Path(kargs.output)
    check_writable(out)
    staging = out.with_name(f".{out.name}.staging-{os.getpid()}")
    split_error = None
    try:
        report = module.convert(kargs.src, staging, options_from(kargs), **_kind_options(kargs))
        try:
            splits = add_splits(staging, entry.splits, in_place=True)
        except GraspDataError as exc:
            split_error, splits = exc, {}
        os.replace(staging, out)
    finally:
        staging.unlink(missing_ok=True)
    report.path = out
    print(report.summary())
    for name, parts in splits.items():
        print(f"  split {name}: " + ", ".join(f"{part} {len(index)}" for part, index in parts.items()))
    if split_error is not None:
        raise GraspDataError(f"{split_error.message}; written without splits (see graspdata split)", out)
    return 0


def _missing_kind(args: argparse.Namespace) -> int:
    if args.dataset:
        return _run_dataset(args)
    _refuse_overrides(args)
    raise SystemExit(
        "graspdata convert: give a KIND (" + ", ".join(converter_modules()) + ") or --dataset NAME"
    )
