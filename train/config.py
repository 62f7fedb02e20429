"""Run configurations: one flat dataclass per network, resolved from defaults, a preset or YAML file, then --set.

Every key is typed; an unknown key or a value of the wrong type is a `ConfigError` naming the key and what is
allowed. Presets are YAML files shipped in `train/presets` with one section per network (docs/train.md).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import yaml

from graspdata.errors import GraspDataError

PRESETS = files("train") / "presets"


class ConfigError(GraspDataError):
    """A config key or value a user gave that the network does not take."""


@dataclass
class RunConfig:
    """Keys every network's run takes (docs/train.md lists each with its meaning)."""

    steps: int = 1000
    seed: int = 0
    batch_size: int = 64
    workers: int = 2
    lr: float = 1e-3
    weight_decay: float = 0.0
    optimizer: str = "adam"
    scheduler: str = "constant"
    warmup_steps: int = 0
    grad_clip: float = 0.0
    log_every: int = 10
    val_every: int = 100
    checkpoint_every: int = 100
    keep_best: bool = True
    best_metric: str = ""
    early_stop: int = 0
    val_limit: int = 0
    data: list[str] = field(default_factory=list)
    split: str = ""
    val_data: list[str] = field(default_factory=list)
    val_split: str = ""
    extra_data: list[str] = field(default_factory=list)
    extra_share: float = 0.0
    val_fold: bool = True
    init: str = ""
    device: str = "auto"
    amp: bool = True
    cpu_amp: Any = "auto"  # auto, true or false (checked in check())
    channels_last: bool = False
    sync_bn: bool = False
    freeze_bn: bool = False  # BatchNorm keeps init's running statistics (fine-tuning on few images)
    threads: int = 0
    deterministic: bool = True

    CHOICES: typing.ClassVar[dict[str, tuple[str, ...]]] = {
        "optimizer": ("adam", "adamw", "sgd"),
        "scheduler": ("constant", "cosine"),
        "device": ("auto", "cpu", "cuda"),
    }
    POSITIVE: typing.ClassVar[tuple[str, ...]] = ("steps", "batch_size", "log_every", "val_every")
    # keys read only in eval mode (validation, inference), never in a training step: `Bundle.model` may replace them
    EVAL_ONLY: typing.ClassVar[tuple[str, ...]] = ()

    def check(self) -> None:
        """Raise ConfigError for values outside their allowed sets or ranges."""
        choices = {**RunConfig.CHOICES, **type(self).CHOICES}
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(f"{key}: {getattr(self, key)!r} is not one of {', '.join(allowed)}")
        for key in (*RunConfig.POSITIVE, *type(self).POSITIVE):
            if getattr(self, key) <= 0:
                raise ConfigError(f"{key}: must be > 0, not {getattr(self, key)}")
        for key in ("workers", "warmup_steps", "early_stop", "val_limit", "threads", "checkpoint_every"):
            if getattr(self, key) < 0:
                raise ConfigError(f"{key}: must be >= 0, not {getattr(self, key)}")
        if not 0.0 <= self.extra_share < 1.0:
            raise ConfigError(f"extra_share: must be in [0, 1), not {self.extra_share}")
        if not self.val_fold and (self.keep_best or self.early_stop):
            raise ConfigError(
                "val_fold: false validates on the training part, which must decide nothing: set keep_best=false "
                "and early_stop=0"
            )
        if self.freeze_bn and not self.init:
            raise ConfigError(
                "freeze_bn: keeps the statistics of the weights the run starts from: set init too"
            )
        if self.freeze_bn and self.sync_bn:
            raise ConfigError(
                "freeze_bn and sync_bn: frozen statistics are not synchronised; set one of them"
            )
        if not (isinstance(self.cpu_amp, bool) or self.cpu_amp == "auto"):
            raise ConfigError(f"cpu_amp: {self.cpu_amp!r} is not one of auto, true, false")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def keys_of(cls: type[RunConfig]) -> dict[str, Any]:
    """key -> declared type of a config class."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def coerce(key: str, value: Any, kind: Any) -> Any:
    """`value` as the declared type `kind`, or ConfigError naming the key."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(kind)
        if value is None and type(None) in options:
            return None
        kind = next(k for k in options if k is not type(None))
        origin = typing.get_origin(kind)
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            value = [value]
        (item,) = typing.get_args(kind)[:1] or (Any,)
        items = [coerce(f"{key}[{i}]", v, item) for i, v in enumerate(value)]
        return items if origin is list else tuple(items)
    if kind is Any:
        return value
    if kind is bool:
        if isinstance(value, bool):
            return value
    elif kind is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind is str:
        if isinstance(value, str):
            return value
        if isinstance(value, int | float) and not isinstance(value, bool):
            return str(value)
    raise ConfigError(f"{key}: expected {getattr(kind, '__name__', kind)}, not {value!r}")


def build(cls: type[RunConfig], values: dict[str, Any], where: str = "") -> RunConfig:
    """A checked config of class `cls` from defaults overridden by `values`."""
    allowed = keys_of(cls)
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in allowed:
            raise ConfigError(f"{where}unknown key {key!r}; allowed: {', '.join(sorted(allowed))}")
        out[key] = coerce(f"{where}{key}", value, allowed[key])
    config = cls(**out)
    config.check()
    return config


def parse_sets(pairs: list[str]) -> dict[str, Any]:
    """['lr=0.01', 'data=[a.h5,b.h5]'] -> {'lr': 0.01, 'data': ['a.h5', 'b.h5']} (values read as YAML)."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set {pair!r}: expected key=value")
        try:
            out[key.strip()] = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError:
            out[key.strip()] = text
    return out


def preset_names() -> list[str]:
    return sorted(p.name.removesuffix(".yaml") for p in PRESETS.iterdir() if p.name.endswith(".yaml"))


def _read_yaml(text: str, where: str) -> dict[str, Any]:
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark else ""
        raise ConfigError(f"{where}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping of keys")
    return data


def load_preset(name: str) -> dict[str, Any]:
    """The sections (network -> keys) of a shipped preset."""
    path = PRESETS / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown preset {name!r}; available: {', '.join(preset_names())}")
    return _read_yaml(path.read_text(encoding="utf-8"), f"preset {name}")


def load_file(path: str | Path) -> dict[str, Any]:
    """A user's YAML config: flat keys, or sections by network name like a preset."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read config ({exc.strerror or exc})", path) from None
    return _read_yaml(text, str(path))


def section(data: dict[str, Any], net: str, nets: tuple[str, ...]) -> dict[str, Any]:
    """The keys for `net` of a preset or file: its section if the file has sections, else the file itself."""
    if any(key in nets for key in data):
        value = data.get(net, {}) or {}
        if not isinstance(value, dict):
            raise ConfigError(f"section {net!r}: expected a mapping of keys")
        return dict(value)
    return dict(data)
