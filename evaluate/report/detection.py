"""Detector AP runs (`grasp-eval detection`): box and mask AP in all and per scene kind, the occluded apart."""

from __future__ import annotations

from pathlib import Path

from evaluate.report import fmt, plot
from evaluate.report.runs import DetectionRun

AP_COLUMNS = (
    ("box_ap50", "box AP@0.5"),
    ("box_ap", "box AP"),
    ("mask_ap50", "mask AP@0.5"),
    ("mask_ap", "mask AP"),
)


def _where(run: DetectionRun) -> str:
    r = run.result
    data = ", ".join(Path(d).name for d in r.get("data", []))
    return f"{data}{', ' + r['split'] if r.get('split') else ''}"


def headline(runs: list[DetectionRun]) -> list[str]:
    lines = []
    for run in runs:
        kinds = run.result["kinds"]
        every = kinds["all"]
        text = (f"Detector ({_where(run)}, {every['images']} images): box AP@0.5 {every['box_ap50']:.3f}, "
                f"mask AP@0.5 {every['mask_ap50']:.3f}")  # fmt: skip
        if "occluded" in kinds:
            text += f"; occluded scenes {kinds['occluded']['box_ap50']:.3f} / {kinds['occluded']['mask_ap50']:.3f}"
        lines.append(text)
    return lines


def section(runs: list[DetectionRun], figures: plot.Figures) -> list[str]:
    lines = [
        "## Detector AP by scene kind",
        "",
        "Box and mask AP (COCO's, pycocotools) of the bundle's detector on the images named, through its own "
        "input path, per scene kind: the occluded scenes show whether it separates a target from what lies "
        "on it. Data that chose its checkpoint would make these selection figures; the demo scores the "
        "held-out test fold, which nothing chose.",
    ]
    for run in runs:
        lines += ["", f"### {run.name}: {_where(run)}", "", *table(run.result)]
    return lines


def table(result: dict) -> list[str]:
    """The AP table of one result, a row per scene kind ("all" first)."""
    head = ["scenes", "images", "objects", *(name for _, name in AP_COLUMNS)]
    rows = [[kind, r["images"], r["objects"], *(f"{r[k]:.3f}" for k, _ in AP_COLUMNS)]
            for kind, r in result["kinds"].items()]  # fmt: skip
    return fmt.table(head, rows)


def provenance(runs: list[DetectionRun]) -> list[str]:
    return [f"- detection {run.name}: {run.result.get('model', '?')} on {_where(run)}" for run in runs]
