"""Where a report's rect, ablate and crossval runs score a training run's network: a bundle records each network's
run directory, checkpoint and step, so a training run is matched to the runs whose bundles hold its weights; the
scored samples are a test part when none of them trained or validated the run (its own split, re-resolved)."""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evaluate.ablate import VARIANTS
from evaluate.predict import folder_name
from evaluate.rectmetric import split_indices
from evaluate.report import fmt
from evaluate.report.ablate import is_baseline
from evaluate.report.metrics import SHORT, baselines_of, label, value
from evaluate.report.rect import model_name, what
from evaluate.report.runs import AblateRun, CrossvalRun, NetScoreRun, RectRun, Run, TrainingRun
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from train.bundle import Bundle
from train.data.sources import select

Weights = dict[Path, str]  # training run directory (resolved) -> "best checkpoint, step 2"


@dataclass(frozen=True)
class Scoring:
    """One evaluation run's score of one bundle on one part of one data file."""

    where: str  # e.g. "rect run rect (tiny.h5, image-50-25-25-seed0/test, exact IoU, top-1)"
    result: str  # e.g. "cascade 50.0% [15.0-85.0%] (2/4)"
    data: str | tuple[str, ...]  # the data file (or files) it scored
    split: str | None  # the part it scored (None: every sample)
    weights: Weights = field(default_factory=dict)


def weights_of(bundle: str | Path) -> Weights:
    """Which checkpoint of which training run each network of the bundle holds; {} when it is not at hand."""
    try:
        networks = Bundle(bundle).networks if str(bundle) else {}
    except GraspDataError:
        return {}
    return {
        Path(e["run"]).resolve(): f"{e.get('checkpoint', '?')} checkpoint, step {e.get('step', '?')}"
        for e in networks.values()
        if e.get("run")
    }


def _rect(run: RectRun) -> list[Scoring]:
    s = run.score
    result = f"{model_name(run)} {fmt.rate(s['accuracy'], s.get('ci'), s.get('correct'), s.get('scored'))}"
    weights = weights_of(str(run.attrs.get("model", "")))
    return [
        Scoring(f"rect run {run.name} ({what(run)})", result, str(s.get("data")), s.get("split"), weights)
    ]


def _score_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _ablate(run: AblateRun) -> list[Scoring]:
    """The full cascade's and the peers' rows (the variants change the cascade; the baselines train nothing)."""
    out = []
    for row in run.rows:
        method = str(row["method"])
        if is_baseline(method) or (method in VARIANTS and method != "cascade"):
            continue
        folder = run.path / folder_name(Path(str(row.get("data", ""))).stem) / folder_name(method)
        s = _score_json(folder / "score.json")
        if not s:
            continue
        where = f"ablate run {run.name} ({row.get('data')}, {s.get('split') or 'all samples'})"
        ci = [row.get("ci_low"), row.get("ci_high")]
        result = f"{method} {fmt.rate(row.get('accuracy'), ci, row.get('correct'), row.get('scored'))}"
        weights = weights_of(str(s.get("model", "")))
        out.append(Scoring(where, result, str(s.get("data")), s.get("split"), weights))
    return out


def _crossval(run: CrossvalRun) -> list[Scoring]:
    """Each fold's trained methods on its own test fold."""
    nets, split = run.summary.get("nets", []), run.summary["split"]
    files = {Path(p).stem: p for p in run.summary.get("data", [])}
    return [
        Scoring(
            f"crossval run {run.name} ({r['data']}, test fold {r['fold']} of {split})",
            f"{r['method']} {fmt.rate(r['accuracy'], None, r['correct'], r['scored'])}",
            files.get(r["data"], r["data"]),
            f"{split}/fold{r['fold']}",
            weights_of(run.path / f"fold{r['fold']}" / "bundles" / str(r["method"])),
        )
        for r in run.summary.get("folds", [])
        if r["method"] in nets
    ]


def _netscore(run: NetScoreRun) -> list[Scoring]:
    """Each network's own validation metric on the scored part (the one its run chose its checkpoint by), with
    the same-sample baselines that validation computes."""
    r = run.record
    files = tuple(str(d) for d in r.get("data", []))
    where = (
        f"score run {run.name} ({', '.join(Path(f).name for f in files)}, {r.get('split') or 'all samples'})"
    )
    out = []
    for name, n in r["networks"].items():
        metric, values = n.get("selection", {}).get("metric"), n.get("metrics", {})
        if metric not in values or not n.get("run"):
            continue
        bases = [
            f"{SHORT.get(b, label(b))} {value(b, values[b])}"
            for b in baselines_of(n["net"], metric)
            if b in values
        ]
        result = f"{name} {label(metric)} {value(metric, values[metric])} of {n.get('items')} items"
        result += f" ({', '.join(bases)})" if bases else ""
        chosen = n["selection"]
        weights = {
            Path(n["run"]).resolve(): f"{chosen.get('checkpoint')} checkpoint, step {chosen.get('step')}"
        }
        out.append(Scoring(where, result, files, r.get("split") or None, weights))
    return out


def scores(runs: Sequence[Run]) -> list[Scoring]:
    """Every score of a bundle among the runs."""
    readers = {"rect": _rect, "ablate": _ablate, "crossval": _crossval, "netscore": _netscore}
    return [s for run in runs if run.kind in readers for s in readers[run.kind](run)]


@functools.cache
def _used(config: str) -> dict[Path, np.ndarray] | None:
    """File (resolved) -> the samples that trained or validated a run of this config (JSON); None when its data
    is not at hand."""
    c = json.loads(config)
    try:
        selection = select(
            list(c.get("data") or []),
            c.get("split", ""),
            list(c.get("val_data") or []),
            c.get("val_split", ""),
            extra=list(c.get("extra_data") or []),
            val_fold=c.get("val_fold", True),
        )
    except (GraspDataError, OSError, ValueError):
        return None
    used: dict[Path, np.ndarray] = {}
    for k, f in enumerate(selection.files):
        seen = np.concatenate([selection.parts["train"][k], selection.parts["val"][k]])
        used[f.path.resolve()] = np.union1d(used.get(f.path.resolve(), seen), seen)
        f.close()
    return used


def held_out(run: TrainingRun, score: Scoring) -> bool | None:
    """Whether no sample the score counted trained or validated the run (None: the data is not at hand)."""
    used = _used(json.dumps(run.record.get("config", {}), sort_keys=True, default=str))
    files = (score.data,) if isinstance(score.data, str) else score.data
    if used is None or not files or not all(Path(f).is_file() for f in files):
        return None
    return all(_apart(Path(f), score.split, used) for f in files)


def _apart(data: Path, split: str | None, used: dict[Path, np.ndarray]) -> bool:
    """Whether none of the samples `split` scores in `data` trained or validated the run."""
    if data.resolve() not in used:
        return True
    with GraspFile(data) as f:
        scored = split_indices(f, split) if split else np.arange(len(f))
    return not np.intersect1d(scored, used[data.resolve()]).size


MARKS = {
    True: "",
    False: " (NOT a test part: some of these samples trained or validated it)",
    None: " (its data is not at hand to check that the part is held out)",
}


def of(run: TrainingRun, found: list[Scoring]) -> list[str]:
    """'rect run X (...): cascade 50.0% (2/4), with its best checkpoint, step 2' for each score of its weights,
    marked where the scored samples are not (or not known to be) a test part of the run."""
    me = run.path.resolve()
    return [
        f"{s.where}: {s.result}, with its {s.weights[me]}{MARKS[held_out(run, s)]}"
        for s in found
        if me in s.weights
    ]
