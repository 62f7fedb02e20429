"""The paper's ablations as one table: the full cascade and each part replaced, the peers and the mask baselines,
scored by the same rectangle metric on the same samples, with the time per frame of each."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from evaluate.baselines import BASELINES, DepthHeuristic, MaskBaseline
from evaluate.cascade import ANY_SCORE, CascadeOptions
from evaluate.models import load_predictor
from evaluate.predict import folder_name, predict
from evaluate.rectmetric import score_files
from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, mask_method
from train.bundle import Bundle

VARIANTS: dict[str, CascadeOptions] = {
    "cascade": CascadeOptions(),
    "centre point (no Q-Net)": CascadeOptions(point="centre"),
    "sampling evaluation (no Y-Net)": CascadeOptions(angle="sampling"),
    "object crop (the paper's order)": CascadeOptions(order="object-crop"),
    "oracle detector": CascadeOptions(detector="oracle"),
    # an image known to show an object gets a grasp, as the peers' and heuristics' always do (docs/evaluate.md)
    "likeliest detection kept": CascadeOptions(fallback_score=ANY_SCORE),
}
DEPTH_HEURISTIC = "depth heuristic (no masks)"
NEEDS_MASKS = {"oracle detector", *(f"{b} (true masks)" for b in BASELINES)}  # left out of mask-less files
COLUMNS = (
    "data",
    "method",
    "accuracy",
    "ci_low",
    "ci_high",
    "correct",
    "scored",
    "legacy_accuracy",
    "ms_per_frame",
)


def _row(data: Path, name: str, folder: Path, split: str, timings: list[float]) -> dict[str, Any]:
    pred = folder / "predictions.h5"
    exact = score_files(pred, data, split=split or None, iou="exact")
    legacy = score_files(pred, data, split=split or None, iou="legacy")
    write_text(folder / "score.json", json.dumps(exact, indent=2) + "\n")
    ci = exact["ci"] or [None, None]
    return {
        "data": data.name,
        "method": name,
        "accuracy": exact["accuracy"],
        "ci_low": ci[0],
        "ci_high": ci[1],
        "correct": exact["correct"],
        "scored": exact["scored"],
        "legacy_accuracy": legacy["accuracy"],
        "ms_per_frame": float(np.median(timings)) if timings else None,
    }


def ablate(
    model: Path,
    datas: list[Path],
    out: Path,
    *,
    split: str = "",
    peers: list[Path] = (),
    variants: list[str] | None = None,
    device: str = "cpu",
    progress: bool = True,
    compare: dict[str, Path] | None = None,
    note: str = "",
) -> list[dict[str, Any]]:
    """Every variant, peer, compared bundle (row name -> bundle, e.g. a simulation-only cascade) and baseline on
    every data file (the part `split` of each, which every file must have; every sample without it); writes
    ablate.md / .csv / .json into `out`, and `note` (what the figures are) into note.txt and under the table."""
    # (row name, the bundle its predictions name as their model, how to make the predictor)
    methods: list[tuple[str | None, Path | None, Any]] = [
        (name, model, lambda o=VARIANTS[name]: load_predictor(model, o, device))
        for name in (variants or VARIANTS)
    ]
    methods += [(n, b, lambda b=b: load_predictor(b, device=device)) for n, b in (compare or {}).items()]
    methods += [(None, p, lambda p=p: load_predictor(p, device=device)) for p in peers]
    methods += [(f"{b} (true masks)", model, lambda b=b: MaskBaseline(b)) for b in BASELINES]
    methods.append((DEPTH_HEURISTIC, None, DepthHeuristic))
    check_names(datas, [(name or _peer_name(source), source, name is None) for name, source, _ in methods])
    if split:
        for data in datas:
            _check_split(data, split)
    rows, maskless = [], []
    for data in datas:
        masked = _masked(data)
        if not masked:
            maskless.append(data.name)
        for name, source, make in methods:
            if name in NEEDS_MASKS and not masked:
                continue
            predictor = make()
            name = name or predictor.name
            folder = out / folder_name(data.stem) / folder_name(name)
            timings: list[float] = []
            with GraspFile(data) as f:
                predict(predictor, source, f, folder / "predictions.h5", split, 5, progress, timings)
            rows.append(_row(data, name, folder, split, timings))
    _write(out, rows, maskless, note)
    return rows


def _peer_name(bundle: Path) -> str:
    """A --peer's row: the name of its network (a cascade bundle compared this way is the row "cascade")."""
    loaded = Bundle(bundle)
    return loaded.generative if loaded.kind == "generative" else "cascade"


def check_names(datas: list[Path], rows: list[tuple[str, Path | None, bool]]) -> None:
    """Refuse two rows (name, bundle, whether a --peer) or two data files that would share a name or a folder:
    the second would overwrite the first's predictions, and the table would show two rows of one name."""
    seen: dict[str, str] = {}
    for data in datas:
        if folder_name(data.stem) in seen:
            raise GraspDataError(f"two data files named {data.stem!r}; give each its own name", data)
        seen[folder_name(data.stem)] = data.stem
    seen = {}
    for name, source, peer in rows:
        other = seen.get(folder_name(name))
        if other is not None:
            hint = "; name a peer with --compare NAME=BUNDLE" if peer else ""
            raise GraspDataError(
                f"two rows would be named {name!r}" + (f" (and {other!r})" if other != name else "") + hint,
                source,
            )
        seen[folder_name(name)] = name


def _masked(data: Path) -> bool:
    with GraspFile(data) as f:
        return mask_method(f) != "none"


def _check_split(data: Path, split: str) -> None:
    """Refuse a data file without the split part NAME/PART (every file is scored on the same part)."""
    name, _, part = split.rpartition("/")
    with GraspFile(data) as f:
        stored = f.splits()
    if part not in stored.get(name, {}):
        have = ", ".join(f"{n}/{p}" for n in stored for p in stored[n]) or "none"
        raise GraspDataError(f"no split part {split} (the file has: {have})", data)


def _write(out: Path, rows: list[dict[str, Any]], maskless: list[str], note: str = "") -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text(out / "ablate.csv", buffer.getvalue())
    write_text(out / "ablate.json", json.dumps(rows, indent=2) + "\n")
    write_text(out / "ablate.md", markdown(rows, maskless) + (f"\n\n{note}" if note else "") + "\n")
    if note:
        write_text(out / "note.txt", note + "\n")


def _pct(value: float | None) -> str:
    return "-" if value is None or value != value else f"{100 * value:.1f}"


def markdown(rows: list[dict[str, Any]], maskless: list[str] = ()) -> str:
    """The table: rectangle-metric accuracy (exact IoU, 95% CI), legacy-IoU accuracy and ms per frame; a note
    names the files without instance masks, where the oracle detector and the mask baselines cannot run."""
    lines = [
        "| data | method | accuracy % (exact IoU) | 95% CI | legacy IoU % | samples | ms / frame |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ms = "-" if r["ms_per_frame"] is None else f"{r['ms_per_frame']:.0f}"
        lines.append(
            f"| {r['data']} | {r['method']} | {_pct(r['accuracy'])} | {_pct(r['ci_low'])}-{_pct(r['ci_high'])} "
            f"| {_pct(r['legacy_accuracy'])} | {r['scored']} | {ms} |"
        )
    if maskless:
        lines += [
            "",
            f"{', '.join(maskless)}: no instance masks, so no oracle detector and no mask baselines.",
        ]
    return "\n".join(lines)
