"""Detector AP runs (`grasp-eval detector-ap`): box and mask AP in all and per scene kind, the occluded apart."""

from __future__ import annotations

from pathlib import Path

from evaluate.report import fmt, plot
from evaluate.report.runs import DetectorAPRun

AP_COLUMNS = (("box_ap50", "box AP@0.5"), ("box_ap", "box AP"), ("mask_ap50", "mask AP@0.5"),
              ("mask_ap", "mask AP"))  # fmt: skip


def _where(run: DetectorAPRun) -> str:
    r = run.result
    data = ", ".join(Path(d).name for d in r.get("data", []))
    return f"{data}{', ' + r['split'] if r.get('split') else ''}"


def _ap(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def headline(runs: list[DetectorAPRun]) -> list[str]:
    lines = []
    for run in runs:
        kinds = run.result["kinds"]
        every = kinds["all"]
        text = (f"Detector {run.name} ({_where(run)}, {every['images']} images): box AP@0.5 "
                f"{_ap(every['box_ap50'])}, mask AP@0.5 {_ap(every['mask_ap50'])}")  # fmt: skip
        if "occluded" in kinds:
            occluded = kinds["occluded"]
            text += f"; occluded scenes {_ap(occluded['box_ap50'])} / {_ap(occluded['mask_ap50'])}"
            if "matched" in occluded:
                text += f", split targets matched {_matched(occluded, 'split')}"
        lines.append(text)
    return lines


def section(runs: list[DetectorAPRun], figures: plot.Figures) -> list[str]:
    lines = [
        "## Detector AP by scene kind",
        "",
        "Box and mask AP (COCO's, pycocotools) of each bundle's detector on the images named, through its own "
        "input path, per scene kind: the occluded scenes show whether it separates a target from what lies "
        "on it. An object is matched where a detection scoring 0.5 or more covers its mask at IoU 0.5 or more, "
        "one detection to one object in score order, counted apart for objects whose visible part is one piece "
        "(whole) and for those another object cuts in two or more pieces of the detector's smallest object size "
        "(split). These are test figures only on images that chose nothing; on the detector's validation data "
        "they are selection figures (the demo scores its own test scenes, captured apart from the "
        "validation scenes that picked the checkpoint).",
    ]
    for run in runs:
        lines += ["", f"### {run.name}: {_where(run)}", "", *table(run.result)]
    return lines


def table(result: dict) -> list[str]:
    """The AP table of one result, a row per scene kind ("all" first); n/a where a kind has no objects. The
    matched objects (whole and split visible parts apart) are "-" in a result from before they were counted."""
    head = ["scenes", "images", "objects", *(name for _, name in AP_COLUMNS), "matched: whole", "split"]
    rows = [[kind, r["images"], r["objects"], *(_ap(r[k]) for k, _ in AP_COLUMNS),
             *(_matched(r, piece) for piece in ("whole", "split"))]
            for kind, r in result["kinds"].items()]  # fmt: skip
    return fmt.table(head, rows)


def _matched(kind: dict, piece: str) -> str:
    if "matched" not in kind:
        return "-"
    hit, objects = kind["matched"][piece]
    return f"{hit}/{objects}"


def provenance(runs: list[DetectorAPRun]) -> list[str]:
    return [f"- detector-ap {run.name}: {run.result.get('model', '?')} on {_where(run)}" for run in runs]
