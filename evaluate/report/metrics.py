"""How the report names and writes each network's validation metrics and their same-run baselines (the
training runs' selection figures and `grasp-train score`'s test figures alike)."""

from __future__ import annotations

from typing import Any

from evaluate.report import fmt

# net -> [(validation metric, [its same-run baselines])]; the first pair is the headline's when no best_metric
CURVES: dict[str, list[tuple[str, list[str]]]] = {
    "ynet": [("acc_30", ["random_30", "mask_30"]), ("acc_15", ["random_15", "mask_15"])],
    "qnet": [("hit_rate", ["centre_rate", "random_rate"])],
    "detector": [("box_ap50", []), ("box_ap", []), ("mask_ap50", []), ("mask_ap", [])],
    "ggcnn2": [("rect_acc", [])],
    "grconvnet": [("rect_acc", [])],
}
LABELS = {
    "acc_30": "angle within 30 deg",
    "acc_15": "angle within 15 deg",
    "random_30": "random angle, within 30",
    "random_15": "random angle, within 15",
    "mask_30": "mask rectangle's angle, within 30",
    "mask_15": "mask rectangle's angle, within 15",
    "hit_rate": "Q-Net's point on a positive",
    "centre_rate": "crop centre on a positive",
    "random_rate": "random mask pixel on a positive",
    "box_ap50": "box AP50",
    "box_ap": "box AP",
    "mask_ap50": "mask AP50",
    "mask_ap": "mask AP",
    "rect_acc": "rectangle metric",
    "val_loss": "validation loss",
}
SHORT = {  # the baselines' names in the headline
    "random_30": "random angle",
    "random_15": "random angle",
    "mask_30": "mask rectangle",
    "mask_15": "mask rectangle",
    "centre_rate": "crop centre",
    "random_rate": "random mask pixel",
}
PERCENT = {"acc_30", "acc_15", "acc_5", "acc_exact", "hit_rate", "rect_acc"}  # and their baselines


def label(metric: str) -> str:
    return LABELS.get(metric, metric)


def value(metric: str, v: Any) -> str:
    """A metric's value as the report writes it: rates in %, AP and losses as numbers."""
    if fmt.missing(v):
        return "-"
    is_rate = metric in PERCENT or metric.startswith(("random_", "mask_", "centre_"))
    return fmt.pct(v) if is_rate else fmt.num(float(v))


def baselines_of(net: str, metric: str) -> list[str]:
    return dict(CURVES.get(net, [])).get(metric, [])
