"""Pictures of real images: for a data file whose `sources` name Cornell or Jacquard, a spread of a run's scored
samples, the worst among them. Each row shows what tells why a real image fails (overlay.rows_figure): the
positive ground truth; the run's own predictions (the top-1 is the picked grasp, as scored) with the cascade's
other candidates; Q-Net's map; the height channel. The candidates, maps and support come from the run's
bundle re-run with the run's options on the sample; a peer shows its quality map; a baseline neither."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from evaluate.cascade import Cascade
from evaluate.peers import Peer
from evaluate.predict import sample_arrays
from evaluate.predictions import Predictions, read_predictions
from evaluate.rectmetric import Truth, read_truth
from evaluate.report import fmt, plot
from evaluate.report.maskbase import scored_indices
from evaluate.report.options import Options
from evaluate.report.overlay import Row, rows_figure
from evaluate.report.picks import Outcome, outcomes
from evaluate.report.qmaps import QMaps, cascade_options, in_image
from evaluate.report.samples import bounds
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from train.bundle import Bundle
from train.data.height import height_image, image_support

REAL_KINDS = ("cornell", "jacquard")  # the `sources` kinds of real images
PANEL = (2.6, 2.3)  # inches per panel: six rows of photographs stay near 1 MB
Model = Cascade | Peer | None


@dataclass
class Scored:
    """One predictions file on the data file: what the rows read of it, and a label for its rows."""

    pred: Predictions
    bundle: Bundle | None  # the bundle that made it (None: a baseline, or not at hand)
    split: str | None  # the part it scored (None: every sample)
    iou: str = "exact"  # the run's IoU kind, for the correct/wrong of each row
    label: str = ""  # e.g. "fold 2"


def is_real(data: GraspFile) -> bool:
    """Whether the file's `sources` attribute names a real-image dataset (kind cornell or jacquard)."""
    sources = data.attrs.get("sources")
    return isinstance(sources, list) and any(
        isinstance(s, dict) and s.get("kind") in REAL_KINDS for s in sources
    )


def scored(path: Path, label: str = "", bundle: Path | None = None) -> Scored:
    """The predictions file at `path` as scored (exact IoU) on the part its `split` attribute names, with its
    bundle (`bundle` when given and at hand, else the one the file names)."""
    pred = read_predictions(path)
    return Scored(
        pred, bundle_of(pred.attrs, bundle), str(pred.attrs.get("split") or "") or None, label=label
    )


def worst_count(rows: int) -> int:
    """How many of `rows` are the worst samples: a third, at least one."""
    return max(1, rows // 3)


def spread(results: list[Outcome], rows: int) -> list[Outcome]:
    """`rows` samples: the worst by top-1 exact IoU, then the rest evenly spaced by it (the best included),
    lowest first; ties by sample id, so the same run always shows the same samples."""
    ranked = sorted(results, key=lambda o: (o.iou, o.sample_id))
    worst = min(rows, worst_count(rows))
    low, rest = ranked[:worst], ranked[worst:]
    k = min(rows - worst, len(rest))
    if k <= 0:
        return low
    at = np.unique(np.round(np.linspace(len(rest) - 1, 0, k)).astype(int))  # one row: the best
    return low + [rest[i] for i in at]


def bundle_of(attrs: dict[str, Any], prefer: Path | None = None) -> Bundle | None:
    """`prefer` when it is a bundle, else the bundle a predictions file names; None for a baseline or one not
    at hand."""
    for path in (prefer, attrs.get("model")):
        if path and (Path(str(path)) / "bundle.json").is_file():
            try:
                return Bundle(str(path))
            except GraspDataError:
                continue
    return None


def model_of(bundle: Bundle | None, attrs: dict[str, Any], device: str) -> Model:
    """The cascade with the predictions' options, or the peer, of `bundle`."""
    if bundle is None:
        return None
    if bundle.kind == "cascade":
        return Cascade(bundle, device, cascade_options(attrs.get("options")))
    return Peer(bundle, device)


@torch.no_grad()
def look(model: Model, arrays: dict[str, Any]) -> tuple[list[tuple], np.ndarray | None, np.ndarray]:
    """What the model saw of one sample: its candidates (u, v, theta, opening px), Q map in the image, height (m)."""
    rgb, depth, filled = arrays["rgb"], arrays["depth"], arrays["depth_filled"]
    K, kind = arrays.get("camera_K"), str(arrays.get("depth_kind", "camera_z"))
    if isinstance(model, Cascade):
        mask, pose = arrays.get("instance_mask"), arrays.get("camera_pose")
        model(rgb, depth, K=K, pose=pose, instance_mask=mask, filled=filled, depth_kind=kind)
        candidates = [(c[1], c[2], c[4], c[5]) for per in model.candidates for c in per]
        maps = in_image(QMaps(list(model.heatmaps), []), filled.shape) if model.candidates else None
        return candidates, maps, height_image(model.support, filled)
    height = height_image(image_support(depth, K, kind), filled)
    if isinstance(model, Peer):
        return [], model.maps(rgb, filled, height)[0], height
    return [], None, height


def _predicted(pred: Predictions, sample_id: str) -> np.ndarray:
    """(K, 5) the run's ranked predictions of one sample (none when it has no row)."""
    where = {s: k for k, s in enumerate(pred.sample_id)}
    return pred.grasps(where[sample_id])[0] if sample_id in where else np.zeros((0, 5), np.float32)


def row(data: GraspFile, truth: Truth, o: Outcome, s: Scored, model: Model) -> Row:
    """One figure row: the sample's image, the run's predictions, the model's candidates, maps and height."""
    arrays = sample_arrays(data, o.index)
    grasps = _predicted(s.pred, o.sample_id)
    positives = truth.params[truth.start[o.index] : truth.start[o.index] + truth.count[o.index]]
    candidates, quality, height = look(model, arrays)
    points = np.asarray([c[:2] for c in candidates]) if candidates else None
    view = bounds(arrays["rgb"].shape, [grasps, positives], points)
    label = f" ({s.label})" if s.label else ""
    # the name on its own line: Jacquard's (a view and a 32-digit ShapeNet id) is as wide as the panel
    title = f"{o.sample_id}{label}\ntop-1 {'correct' if o.correct else 'wrong'}, IoU {o.iou:.2f}"
    return Row(title, arrays["rgb"], grasps, candidates, quality, height, positives, view)


def pool(data: GraspFile, runs: list[Scored]) -> dict[str, tuple[Outcome, Scored]]:
    """Every scored sample of the predictions files (one file per sample, as folds are), by sample id."""
    return {
        o.sample_id: (o, s)
        for s in runs
        for o in outcomes(s.pred, data, scored_indices(data, s.split), s.iou)
    }


def rows(data: GraspFile, runs: list[Scored], options: Options) -> list[Row]:
    """The figure rows of a spread of the samples the predictions files scored, each model built once."""
    found = pool(data, runs)
    truth, models, out = read_truth(data), {}, []
    for o in spread([o for o, _ in found.values()], options.real_rows):
        s = found[o.sample_id][1]
        if id(s) not in models:
            models[id(s)] = model_of(s.bundle, s.pred.attrs, options.device)
        out.append(row(data, truth, o, s, models[id(s)]))
    return out


def caption(rows: int, what: str) -> str:
    """The text above the figure: which samples it shows and what each panel is."""
    return (
        f"Real images ({what}): {rows} samples, the {worst_count(rows)} worst by the top-1 prediction's exact "
        "IoU with its best-overlapping positive, then the others evenly spaced over the rest by that IoU "
        "(ties by sample id). Per row: the positive ground truth (green); the run's own predictions as "
        "scored (the top-1, the picked grasp, red; the next ones yellow) with the cascade's candidates "
        "(orange closing axes); Q-Net's quality over the object crops (a peer: its quality map); the height "
        "above the fitted support that the networks read. Candidates, maps and height come from the run's "
        "bundle re-run on the sample with the run's options."
    )


def section(
    data: GraspFile, runs: list[Scored], figures: plot.Figures, name: str, what: str, options: Options
) -> list[str]:
    """The caption and the link of the figure saved as `name`; nothing when no sample was scored."""
    drawn = rows(data, runs, options)
    if not drawn:
        return []
    path = figures.save(rows_figure(drawn, PANEL), name)
    return [caption(len(drawn), what), "", fmt.figure(path, f"real images, {what}")]
