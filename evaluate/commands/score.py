"""`grasp-eval score PRED.h5 --data FILE [--split NAME/PART] [--legacy-iou] [--top K] [--json]`."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from evaluate.rectmetric import score_files

OBJECT_ROWS = 20  # the table lists this many objects, lowest accuracy first; --json lists all


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, not {value}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("score", help="the rectangle metric of a predictions file against a data file")
    parser.add_argument("predictions", type=Path, help="predictions file (.h5, docs/FORMAT.md 'Predictions')")
    parser.add_argument(
        "--data", type=Path, required=True, help="the unified .h5 file holding the ground truth"
    )
    parser.add_argument(
        "--split",
        metavar="NAME/PART",
        help="score the samples of /splits/NAME/PART (default: the predictions' split)",
    )
    parser.add_argument(
        "--legacy-iou", action="store_true", help="rasterised IoU, as the published numbers count it"
    )
    parser.add_argument(
        "--top",
        type=_positive,
        default=1,
        metavar="K",
        help="a hit if any of the first K is correct (default 1)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    iou = "legacy" if args.legacy_iou else "exact"
    summary = score_files(args.predictions, args.data, split=args.split, iou=iou, top=args.top)
    print(json.dumps(summary, indent=2) if args.json else table(summary))
    return 0


def _percent(value: float | None) -> str:
    return "-" if value is None or math.isnan(value) else f"{100 * value:.1f}%"


def _row(name: str, entry: dict[str, Any], width: int) -> str:
    ci = entry["ci"]
    interval = f"[{_percent(ci[0])}, {_percent(ci[1])}]" if ci else "-"
    accuracy = _percent(entry["accuracy"])
    return f"  {name:<{width}} {entry['correct']:>8} {entry['scored']:>8} {accuracy:>9}  {interval}"


def _section(title: str, rows: list[tuple[str, dict[str, Any]]], width: int) -> list[str]:
    header = f"  {'':<{width}} {'correct':>8} {'scored':>8} {'accuracy':>9}  95% CI (Wilson)"
    return ["", title, header, *(_row(name, entry, width) for name, entry in rows)]


def table(summary: dict[str, Any]) -> str:
    """The summary as a readable table: overall, per source, per object, then what was not scored."""
    split = summary["split"] or "all samples"
    if summary["split_from"] == "predictions":
        split += " (the predictions file's split)"
    iou = "exact polygon IoU" if summary["iou"] == "exact" else "legacy rasterised IoU"
    sources = [(name or "(no prefix)", entry) for name, entry in summary["per_source"].items()]
    objects_title, objects = _objects(summary["per_object"])
    width = max(len(name) for name, _ in [("overall", None), *sources, *objects])
    model = f"  (model {summary['model']})" if summary["model"] else ""
    lines = [
        f"predictions  {summary['predictions']}{model}",
        f"data         {summary['data']}, {split}",
        f"metric       top-{summary['top']}: IoU > {summary['iou_threshold']} ({iou}) and angle <= "
        f"{summary['angle_threshold_deg']:g} deg with a positive rectangle",
        *_section("overall", [("all", summary)], width),
        *_section("per source", sources, width),
        *(_section(objects_title, objects, width) if objects else []),
        "",
        *_notes(summary),
    ]
    return "\n".join(lines).rstrip()


def _objects(per_object: dict[str, dict[str, Any]]) -> tuple[str, list[tuple[str, dict[str, Any]]]]:
    """The title and rows of the per-object section: the lowest accuracies first, none if no object is known."""
    scored = {name: entry for name, entry in per_object.items() if entry["scored"]}
    if set(scored) <= {""}:
        return "", []
    worst = sorted(scored.items(), key=lambda item: (item[1]["accuracy"], item[0]))[:OBJECT_ROWS]
    title = "per object"
    if len(scored) > OBJECT_ROWS:
        title += f" ({OBJECT_ROWS} lowest of {len(scored)}; all in --json)"
    return title, [(name or "(unknown)", entry) for name, entry in worst]


def _notes(summary: dict[str, Any]) -> list[str]:
    notes = []
    if summary["without_positive"]:
        notes.append(
            f"not scored: {summary['without_positive']} sample(s) without a positive rectangle "
            "(ids in --json: without_positive_ids)"
        )
    if summary["missing"]:
        notes.append(
            f"counted as misses: {summary['missing']} sample(s) with no predictions in the file (missing_ids)"
        )
    if summary["empty"]:
        notes.append(f"counted as misses: {summary['empty']} sample(s) whose prediction list is empty")
    if summary["outside_split"]:
        notes.append(
            f"ignored: predictions for {summary['outside_split']} sample(s) outside {summary['split']}"
        )
    return notes
