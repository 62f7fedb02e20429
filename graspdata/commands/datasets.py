"""`graspdata datasets [--registry datasets.yaml] [--json]`: the registry's entries and their state."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from graspdata.commands.convert import converter_modules
from graspdata.registry import DEFAULT_REGISTRY, Dataset, load_registry


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("datasets", help="list the datasets of the registry (datasets.yaml)")
    parser.add_argument(
        "--registry", type=Path, default=DEFAULT_REGISTRY, help="registry file (default: ./datasets.yaml)"
    )
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=_run)


def describe(entry: Dataset, kinds: set[str]) -> dict:
    """What `graspdata datasets --json` shows for one entry."""
    return {
        "name": entry.name,
        "kind": entry.kind,
        "converter": entry.kind in kinds,
        "path": str(entry.path),
        "path_exists": entry.path.is_dir(),
        "path_variables": list(entry.path_variables),
        "output": str(entry.output),
        "converted": entry.output.is_file(),
        "options": entry.options,
        "splits": [spec.label for spec in entry.splits],
    }


def _run(args: argparse.Namespace) -> int:
    kinds = set(converter_modules())
    rows = [describe(entry, kinds) for entry in load_registry(args.registry).values()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max((len(r["name"]) for r in rows), default=4)
    for r in rows:
        state = [
            "" if r["converter"] else "no converter yet",
            "" if r["path_exists"] else _missing(r["path_variables"]),
            "converted" if r["converted"] else "not converted",
        ]
        print(
            f"{r['name']:<{width}}  {r['kind']:<9} {os.path.relpath(r['path'])} -> {os.path.relpath(r['output'])}"
        )
        print(
            f"{'':<{width}}  {', '.join(s for s in state if s)}; splits: {', '.join(r['splits']) or 'none'}"
        )
    return 0


def _missing(variables: list[str]) -> str:
    """How `graspdata datasets` says that an entry's source folder is absent, and how to point at it."""
    how = " or ".join([f"set {var}" for var in variables] + ["convert with --root DIR"])
    return f"source missing ({how})"
