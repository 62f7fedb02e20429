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
        lines.append(text)
    return lines


def section(runs: list[DetectorAPRun], figures: plot.Figures) -> list[str]:
    lines = [
        "## Detector AP by scene kind",
        "",
        "Box and mask AP (COCO's, pycocotools) of each bundle's detector on the images named, through its own "
        "input path, per scene kind: the occluded scenes show whether it separates a target from what lies "
        "on it. These are test figures only on images that chose nothing; on the detector's validation data "
        "they are selection figures (the demo scores its own test scenes, captured apart from the "
        "validation scenes that picked the checkpoint).",
    ]
    for run in runs:
        lines += ["", f"### {run.name}: {_where(run)}", "", *table(run.result)]
    return lines


def table(result: dict) -> list[str]:
    """The AP table of one result, a row per scene kind ("all" first); n/a where a kind has no objects."""
    head = ["scenes", "images", "objects", *(name for _, name in AP_COLUMNS)]
    rows = [[kind, r["images"], r["objects"], *(_ap(r[k]) for k, _ in AP_COLUMNS)]
            for kind, r in result["kinds"].items()]  # fmt: skip
    return fmt.table(head, rows)


def provenance(runs: list[DetectorAPRun]) -> list[str]:
    return [f"- detector-ap {run.name}: {run.result.get('model', '?')} on {_where(run)}" for run in runs]
