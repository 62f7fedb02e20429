"""datasets.yaml: the registry of named datasets (kind, source, output, conversion options, splits).

The schema is in docs/datasets.md. Every problem is one line naming the yaml file and the key, e.g.
`datasets.yaml: datasets.jacquard.splits[0].folds: folds must be an integer >= 2, not 1`. `path` and
`output` may name environment variables, `${VAR}` or `${VAR:-default}` (the default when VAR is unset or
empty), so an entry can point where each user keeps a dataset.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from graspdata.errors import GraspDataError
from graspdata.splits import SplitSpec

VERSION = 1
DEFAULT_REGISTRY = Path("datasets.yaml")
ENTRY_KEYS = {"kind", "path", "output", "options", "splits"}
REQUIRED_KEYS = ("kind", "path", "output")
SPLIT_KEYS = {"kind", "seed", "folds", "fractions", "name"}
RESERVED_OPTIONS = {"src", "o", "output", "h", "help"}
_NAME = re.compile(r"[A-Za-z0-9_.-]+")
_VARIABLE = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?::-([^}]*))?\}")
_SCALAR = (str, int, float, bool)


@dataclass(frozen=True)
class Dataset:
    """One registry entry; `path` and `output` are absolute (given relative to the yaml file)."""

    name: str
    kind: str
    path: Path
    output: Path
    options: dict[str, Any]
    splits: tuple[SplitSpec, ...]
    registry: Path
    path_variables: tuple[str, ...] = ()  # the environment variables `path` names
    root_given: bool = False  # `path` comes from --root

    def with_path(self, path: Path) -> Dataset:
        """The entry with another source folder (`convert --dataset NAME --root DIR`)."""
        return replace(self, path=path.absolute(), path_variables=(), root_given=True)

    def check_source(self) -> None:
        """A one-line GraspDataError naming the source folder and how to point at it, unless it exists."""
        if self.path.is_dir():
            return
        if self.root_given:
            raise GraspDataError(f"datasets.{self.name}: --root {self.path}: no such folder", self.registry)
        how = [f"set {var}=DIR" for var in self.path_variables] + ["give --root DIR"]
        raise GraspDataError(
            f"datasets.{self.name}.path: no source folder {self.path} (put the dataset there, "
            f"{' or '.join(how)}; see docs/datasets.md)",
            self.registry,
        )

    def flags(self) -> list[str]:
        """The options as the converter's command-line flags: {depth: stereo} -> ['--depth=stereo']."""
        out: list[str] = []
        for key, value in self.options.items():
            flag = "--" + key.lstrip("-").replace("_", "-")
            if isinstance(value, list):
                out += [flag, *map(str, value)]
            elif value is True:
                out.append(flag)
            elif value is not False and value is not None:
                out.append(f"{flag}={value}")
        return out


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe loader that refuses a key given twice in one mapping (PyYAML keeps the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


def load_registry(path: str | Path = DEFAULT_REGISTRY) -> dict[str, Dataset]:
    """name -> Dataset for every entry of the registry file; GraspDataError on any problem."""
    path = Path(path)
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except FileNotFoundError:
        raise GraspDataError("no such registry file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GraspDataError(f"cannot read the registry ({exc})", path) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise GraspDataError(f"invalid YAML: {problem}", path, mark.line + 1 if mark else None) from None
    return _Parser(path).registry(data)


def get_dataset(path: str | Path, name: str) -> Dataset:
    """The entry called `name`; a clear error listing the known names otherwise."""
    registry = load_registry(path)
    if name not in registry:
        known = ", ".join(registry) or "none"
        raise GraspDataError(f"datasets.{name}: no such dataset (known: {known})", path)
    return registry[name]


class _Parser:
    """Validates the loaded YAML, raising GraspDataError('<file>: <key>: <problem>')."""

    def __init__(self, path: Path):
        self.path = path
        self.base = path.absolute().parent

    def fail(self, key: str, problem: str) -> GraspDataError:
        return GraspDataError(f"{key}: {problem}" if key else problem, self.path)

    def mapping(self, value: Any, key: str, allowed: set[str] | None = None) -> dict:
        """`value` as a dict whose keys are all in `allowed` (any keys when None)."""
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a mapping, not {type(value).__name__}")
        for k in value:
            if allowed is not None and k not in allowed:
                raise self.fail(key, f"unknown key {k!r} (allowed: {', '.join(sorted(allowed))})")
        return value

    def registry(self, data: Any) -> dict[str, Dataset]:
        if data is None:
            raise self.fail("", "the registry is empty (expected version: 1 and datasets:)")
        data = self.mapping(data, "", {"version", "datasets"})
        if data.get("version") != VERSION:
            raise self.fail("version", f"must be {VERSION}, not {data.get('version')!r}")
        datasets = self.mapping(data.get("datasets") or {}, "datasets")
        return {str(name): self.entry(str(name), entry) for name, entry in datasets.items()}

    def entry(self, name: str, entry: Any) -> Dataset:
        key = f"datasets.{name}"
        if not _NAME.fullmatch(name):
            raise self.fail(key, "a dataset name is letters, digits and _ . - only")
        entry = self.mapping(entry, key, ENTRY_KEYS)
        for field in REQUIRED_KEYS:
            value = entry.get(field)
            if not isinstance(value, str) or not value.strip():
                raise self.fail(f"{key}.{field}", "required, a non-empty string")
        path, variables = self.expand(entry["path"], f"{key}.path")
        output, _ = self.expand(entry["output"], f"{key}.output")
        return Dataset(
            name=name,
            kind=entry["kind"],
            path=(self.base / path).resolve(),
            output=(self.base / output).resolve(),
            options=self.options(entry.get("options") or {}, f"{key}.options"),
            splits=self.splits(entry.get("splits") or [], f"{key}.splits"),
            registry=self.path,
            path_variables=variables,
        )

    def expand(self, value: str, key: str) -> tuple[str, tuple[str, ...]]:
        """`value` with each ${VAR} or ${VAR:-default} replaced, and the names of the variables."""
        if "${" in _VARIABLE.sub("", value):
            raise self.fail(key, f"malformed ${{...}} in {value!r} (write ${{VAR}} or ${{VAR:-DEFAULT}})")

        def substitute(match: re.Match) -> str:
            name, default = match.groups()
            if os.environ.get(name):
                return os.environ[name]
            if default is None:
                raise self.fail(
                    key, f"environment variable {name} is not set (or write ${{{name}:-DEFAULT}})"
                )
            return default

        return _VARIABLE.sub(substitute, value), tuple(m.group(1) for m in _VARIABLE.finditer(value))

    def options(self, options: Any, key: str) -> dict[str, Any]:
        options = self.mapping(options, key)
        for flag, value in options.items():
            where = f"{key}.{flag}"
            if not isinstance(flag, str) or flag.lstrip("-").replace("_", "-") in RESERVED_OPTIONS:
                raise self.fail(where, "not a converter option (path and output are entry keys)")
            values = value if isinstance(value, list) else [value]
            if not all(v is None or isinstance(v, _SCALAR) for v in values):
                raise self.fail(where, "must be a string, number, boolean or a list of them")
        return dict(options)

    def splits(self, splits: Any, key: str) -> tuple[SplitSpec, ...]:
        if not isinstance(splits, list):
            raise self.fail(key, f"must be a list, not {type(splits).__name__}")
        specs = tuple(self.split(s, f"{key}[{i}]") for i, s in enumerate(splits))
        labels = [s.label for s in specs]
        for i, label in enumerate(labels):
            if label in labels[:i]:
                raise self.fail(f"{key}[{i}]", f"split name {label!r} used twice")
        return specs

    def split(self, split: Any, key: str) -> SplitSpec:
        split = self.mapping(split, key, SPLIT_KEYS)
        if "seed" not in split:
            raise self.fail(f"{key}.seed", "required (an integer: the same seed gives the same split)")
        fractions = split.get("fractions")
        try:
            return SplitSpec(
                kind=split.get("kind"),
                seed=split["seed"],
                folds=split.get("folds"),
                fractions=fractions.split(",") if isinstance(fractions, str) else fractions,
                name=split.get("name"),
            )
        except (TypeError, ValueError) as exc:
            raise self.fail(key, str(exc)) from None
