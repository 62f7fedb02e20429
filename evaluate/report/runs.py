"""The runs a report reads: each path is recognised by the files its command writes, and loaded.

training   grasp-train run directory: config.yaml, metrics.csv, summary.json (timings.csv, env.json)
rect       grasp-eval rect run directory: predictions.h5 and score.json
ablate     grasp-eval ablate run directory: ablate.json (and ablate.md, ablate.csv)
speed      grasp-eval speed -o FILE.json: {device, threads, models, ...}
sim        grasp-eval sim run directory (run.json, summary.json {results, scenes, run}), or the JSON that
           `grasp-eval sim --json` prints: {kind: {method: {successes, attempts, rate, ...}}}
detector-ap  grasp-eval detector-ap -o FILE.json: {format: graspkit-detector-ap, model, data, split, kinds}
crossval   grasp-eval crossval -o DIR: crossval.json {split, nets, data, compare, folds, methods}, and per fold
           fold{i}/runs/<net>, fold{i}/bundles/<method>, fold{i}/eval/<data stem>/<method>/
A path that is none of these is a one-line error.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from evaluate.predictions import read_predictions
from graspdata.errors import GraspDataError

KINDS = ("training", "rect", "ablate", "speed", "detector-ap", "sim", "crossval")
SIM_FORMAT = "graspkit-sim-eval"  # run.json's format (evaluate.sim.runner)
KNOWN = (
    "a training, rect, ablate, crossval or sim run directory, or a speed, detector-ap, score or sim JSON file"
)
DETECTOR_AP_FORMAT = "graspkit-detector-ap"  # grasp-eval detector-ap's JSON (evaluate.detector_ap)
NETSCORE_FORMAT = "graspkit-netscore"  # grasp-train score's JSON (train.score)
AP_ROW = {"images", "objects", "box_ap50", "box_ap", "mask_ap50", "mask_ap"}


@dataclass
class Run:
    path: Path
    name: str = ""

    kind = ""


@dataclass
class TrainingRun(Run):
    record: dict[str, Any] = field(default_factory=dict)  # config.yaml: net, origin, config
    summary: dict[str, Any] = field(default_factory=dict)
    metrics: list[dict[str, float | str | None]] = field(default_factory=list)
    timings: list[dict[str, float | str | None]] = field(default_factory=list)
    env: dict[str, Any] = field(default_factory=dict)

    kind = "training"

    @property
    def net(self) -> str:
        return str(self.record["net"])


@dataclass
class RectRun(Run):
    score: dict[str, Any] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)  # the predictions file's root attributes

    kind = "rect"

    @property
    def predictions(self) -> Path:
        return self.path / "predictions.h5"


@dataclass
class AblateRun(Run):
    rows: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""  # what the figures are (grasp-eval ablate --note)

    kind = "ablate"


@dataclass
class SpeedRun(Run):
    result: dict[str, Any] = field(default_factory=dict)

    kind = "speed"


@dataclass
class DetectorAPRun(Run):
    result: dict[str, Any] = field(default_factory=dict)  # {model, data, split, kinds: {kind: {images, ...}}}

    kind = "detector-ap"


@dataclass
class NetScoreRun(Run):
    record: dict[str, Any] = field(default_factory=dict)  # {bundle, data, split, networks: {name: {...}}}

    kind = "netscore"


@dataclass
class SimRun(Run):
    results: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)  # kind -> method -> entry
    notes: dict[str, Any] = field(default_factory=dict)  # per kind: scenes, objects, occlusion
    settings: dict[str, Any] = field(default_factory=dict)  # run.json
    paired: dict[str, Any] = field(default_factory=dict)  # evaluate.sim.paired.compare; {} in older summaries

    kind = "sim"


@dataclass
class CrossvalRun(Run):
    summary: dict[str, Any] = field(default_factory=dict)  # crossval.json

    kind = "crossval"

    @property
    def methods(self) -> list[dict[str, Any]]:
        """Per (data, method): folds (accuracy per fold), mean, std, correct, scored, ci."""
        return list(self.summary["methods"])

    @property
    def folds(self) -> list[int]:
        """The fold indices that were scored."""
        return sorted({int(r["fold"]) for r in self.summary.get("folds", [])})


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise GraspDataError(f"cannot read ({exc.strerror or exc})", path) from None
    except ValueError as exc:
        raise GraspDataError(f"is not valid JSON ({exc})", path) from None


def _number(text: str) -> float | str | None:
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _csv(path: Path) -> list[dict[str, float | str | None]]:
    if not path.is_file():
        return []
    try:
        with path.open(encoding="utf-8", newline="") as f:
            return [{k: _number(v or "") for k, v in row.items()} for row in csv.DictReader(f)]
    except (OSError, csv.Error) as exc:
        raise GraspDataError(f"cannot read the CSV ({exc})", path) from None


def _training(path: Path) -> TrainingRun:
    try:
        record = yaml.safe_load((path / "config.yaml").read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise GraspDataError(f"cannot read the run's config ({exc})", path / "config.yaml") from None
    if not isinstance(record, dict) or not {"net", "config"} <= set(record):
        raise GraspDataError("not a training run's config (needs net and config)", path / "config.yaml")
    if not (path / "summary.json").is_file():
        raise GraspDataError("a training run without summary.json (still running, or interrupted?)", path)
    env = _json(path / "env.json") if (path / "env.json").is_file() else {}
    return TrainingRun(
        path,
        record=record,
        summary=_json(path / "summary.json"),
        metrics=_csv(path / "metrics.csv"),
        timings=_csv(path / "timings.csv"),
        env=env,
    )


def _rect(path: Path) -> RectRun:
    score = _json(path / "score.json")
    if not isinstance(score, dict) or "accuracy" not in score:
        raise GraspDataError("not a rectangle-metric summary (no accuracy)", path / "score.json")
    return RectRun(path, score=score, attrs=read_predictions(path / "predictions.h5").attrs)


def _ablate(path: Path) -> AblateRun:
    rows = _json(path / "ablate.json")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) and "method" in r for r in rows):
        raise GraspDataError("not an ablation table (a list of rows with a method)", path / "ablate.json")
    note = path / "note.txt"
    return AblateRun(path, rows=rows, note=note.read_text(encoding="utf-8").strip() if note.is_file() else "")


CROSSVAL_KEYS = {"data", "method", "folds", "mean", "std", "correct", "scored", "ci"}


def _crossval(path: Path) -> CrossvalRun:
    summary = _json(path / "crossval.json")
    methods = summary.get("methods") if isinstance(summary, dict) else None
    if (
        not isinstance(methods, list)
        or not methods
        or not all(isinstance(m, dict) and set(m) >= CROSSVAL_KEYS for m in methods)
        or "split" not in summary
    ):
        raise GraspDataError(
            "not a cross-validation summary (split, methods with mean, std and folds)", path / "crossval.json"
        )
    return CrossvalRun(path, summary=summary)


def is_sim_results(value: Any) -> bool:
    """Whether `value` is {kind: {method: {successes, attempts, rate, ...}}}."""
    return (
        isinstance(value, dict)
        and bool(value)
        and all(
            isinstance(methods, dict)
            and bool(methods)
            and all(
                isinstance(e, dict) and {"successes", "attempts", "rate"} <= set(e) for e in methods.values()
            )
            for methods in value.values()
        )
    )


def _sim(path: Path, data: Any, settings: dict[str, Any]) -> SimRun:
    wrapped = isinstance(data, dict) and "results" in data  # summary.json, not the bare --json output
    results = data["results"] if wrapped else data
    if not is_sim_results(results):
        raise GraspDataError("not a simulation summary ({kind: {method: {successes, attempts, rate}}})", path)
    notes, paired = (data.get("scenes", {}), data.get("paired", {})) if wrapped else ({}, {})
    return SimRun(
        path,
        results=results,
        notes=notes,
        settings=settings or (data.get("run", {}) if wrapped else {}),
        paired=paired,
    )


def _sim_dir(path: Path) -> SimRun:
    if not (path / "summary.json").is_file():
        raise GraspDataError(
            "a simulation run without summary.json (unfinished? run grasp-eval sim on it)", path
        )
    return _sim(path / "summary.json", _json(path / "summary.json"), _json(path / "run.json"))


def _detector_ap(path: Path, data: dict[str, Any]) -> DetectorAPRun:
    kinds = data.get("kinds")
    rows = kinds.values() if isinstance(kinds, dict) else []
    if (
        not isinstance(kinds, dict)
        or "all" not in kinds
        or not all(isinstance(r, dict) and set(r) >= AP_ROW for r in rows)
    ):
        raise GraspDataError(
            f"not a detector-ap result (kinds with all, each with {', '.join(sorted(AP_ROW))})", path
        )
    return DetectorAPRun(path, result=data)


def _json_file(path: Path) -> Run:
    data = _json(path)
    if isinstance(data, dict) and {"device", "threads", "models"} <= set(data) and data["models"]:
        return SpeedRun(path, result=data)
    if isinstance(data, dict) and data.get("format") == DETECTOR_AP_FORMAT:
        return _detector_ap(path, data)
    if (
        isinstance(data, dict)
        and data.get("format") == NETSCORE_FORMAT
        and isinstance(data.get("networks"), dict)
    ):
        return NetScoreRun(path, record=data)
    if isinstance(data, dict) and ("results" in data or is_sim_results(data)):
        return _sim(path, data, {})
    raise GraspDataError(f"not a run of a known kind (expected {KNOWN})", path)


def _is_sim_dir(path: Path) -> bool:
    """Whether `path` holds the run.json of `grasp-eval sim`."""
    try:
        record = json.loads((path / "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and record.get("format") == SIM_FORMAT


def load_run(path: str | Path) -> Run:
    """The run at `path`, recognised by its files; a one-line error for anything else."""
    path = Path(path)
    if not path.exists():
        raise GraspDataError("no such file or directory", path)
    if path.is_file() and path.name == "summary.json" and _is_sim_dir(path.parent):
        path = path.parent
    if path.is_file() and path.name == "crossval.json":
        path = path.parent
    if path.is_file():
        run = _json_file(path) if path.suffix == ".json" else None
    elif (path / "config.yaml").is_file():
        run = _training(path)
    elif (path / "ablate.json").is_file():
        run = _ablate(path)
    elif (path / "crossval.json").is_file():
        run = _crossval(path)
    elif (path / "score.json").is_file() and (path / "predictions.h5").is_file():
        run = _rect(path)
    elif _is_sim_dir(path):
        run = _sim_dir(path)
    else:
        run = None
    if run is None:
        raise GraspDataError(f"not a run of a known kind (expected {KNOWN})", path)
    run.path = path
    return run


def load_runs(paths: list[str | Path]) -> list[Run]:
    """Every run, named by its folder or file name (with its parent's when two share one)."""
    runs = [load_run(p) for p in paths]
    names = [r.path.stem if r.path.is_file() else r.path.name for r in runs]
    for run, name in zip(runs, names, strict=True):
        run.name = f"{run.path.parent.name}/{name}" if names.count(name) > 1 else name
    return runs
