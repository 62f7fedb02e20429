"""Q-Net's heat maps of a few samples: the predictions' cascade bundle re-run with the predictions' options.

Each object the cascade finds gets its quality map in its crop's frame, the crop matrix (image -> crop) and
the point the cascade chose (Q-Net's best pixel on the object's mask, or the rectangle's centre with
--point centre).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import cv2
import numpy as np
import torch

from evaluate.cascade import Cascade, CascadeOptions


@dataclass
class QMaps:
    maps: list[tuple[np.ndarray, np.ndarray]]  # (quality map in the crop frame, 2x3 image -> crop matrix)
    points: list[tuple[float, float, float, float]]  # (u, v, Q, opening px) chosen per object, image pixels


def cascade_options(options: Any) -> CascadeOptions:
    """The CascadeOptions a predictions file's `options` attribute records (unknown keys ignored; a file written
    before `proposals` or `second_look` existed ran its bundle's own proposals and no second look)."""
    names = {f.name for f in fields(CascadeOptions)}
    given = {"proposals": 0, "second_look": 0, **options} if isinstance(options, dict) else {}
    return CascadeOptions(**{k: v for k, v in given.items() if k in names})


@torch.no_grad()
def qmaps(cascade: Cascade, arrays: dict[str, np.ndarray]) -> QMaps:
    """The objects, heat maps and chosen points of the cascade on one sample's arrays."""
    filled = cascade.fit(
        arrays["depth"],
        arrays.get("camera_K"),
        str(arrays.get("depth_kind", "camera_z")),
        arrays["depth_filled"],
    )
    objects = cascade.objects(arrays["rgb"], filled, arrays.get("instance_mask"))
    if not objects:
        return QMaps([], [])
    points = cascade.points(filled, objects)
    return QMaps(list(cascade.heatmaps), points)


def in_image(maps: QMaps, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) the quality maps moved into the image (the highest where crops overlap), NaN outside them."""
    h, w = shape
    out = np.full((h, w), np.nan, np.float32)
    for q, matrix in maps.maps:
        inverse = cv2.invertAffineTransform(np.asarray(matrix, np.float64))
        moved = cv2.warpAffine(
            np.asarray(q, np.float32),
            inverse,
            (w, h),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=float("nan"),
        )
        out = np.where(np.isnan(out), moved, np.fmax(out, moved))
    return out
