"""Reading training inputs from unified files: crops through affine maps, object rectangles, supports, RGB.

Crops come from `GraspFile.read_warped`, which renders them with the rules of `graspdata expand` and caches the
last decoded images per process, so an on-the-fly crop equals the expanded one and many crops of one image
decode it once. Label maps of a crop are drawn from every rectangle of the sample moved into the crop (those
that leave it included), so a crop's labels are the image's labels resampled.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from graspdata.expand.transform import centre_of, rotation
from graspdata.format import GraspFile
from graspdata.masks import min_area_rect
from graspdata.sample import Grasps
from graspdata.support import Support
from train.data.height import crop_height, image_support

RGB_MEAN, RGB_STD = 0.5, 0.25  # rgb / 255 is normalised as (x - mean) / std
_RECTS = 4096  # object rectangles remembered per process
_SUPPORTS = 4096  # fitted supports remembered per process


class Reader:
    """The files of a run, with the minimum-area rectangles of their objects and the supports of their images
    remembered per process."""

    def __init__(self, files: Sequence[GraspFile]):
        self.files = list(files)
        self._rects: dict[tuple[int, int, int], np.ndarray | None] = {}
        self._supports: dict[tuple[int, int], Support | None] = {}

    def __getstate__(self) -> dict[str, Any]:
        return {"files": self.files, "_rects": {}, "_supports": {}}

    def support(self, f: int, i: int) -> Support | None:
        """The support fitted to sample i's captured depth (train.data.height), None if it has too little."""
        key = (f, i)
        if key not in self._supports:
            if len(self._supports) >= _SUPPORTS:
                self._supports.clear()
            a = self.read(f, i, ("depth", "camera_K"))
            self._supports[key] = image_support(a["depth"], a["camera_K"], self.files[f].attrs["depth_kind"])
        return self._supports[key]

    def height_crop(self, f: int, i: int, depth: np.ndarray, matrix: np.ndarray) -> np.ndarray:
        """The heights (m) of a hole-filled depth crop that `matrix` cut from sample i."""
        return crop_height(self.support(f, i), depth, matrix)

    def read(self, f: int, i: int, fields: Sequence[str]) -> dict[str, np.ndarray]:
        return self.files[f].read(i, tuple(fields))

    def grasps(self, f: int, i: int) -> Grasps:
        return self.files[f].grasps(i)

    def warped(
        self, f: int, i: int, fields: Sequence[str], matrix: np.ndarray, size: tuple[int, int]
    ) -> dict[str, np.ndarray]:
        """Fields of sample i rendered through `matrix` (source -> output) into an output of `size`."""
        every = (
            range(len(self.grasps(f, i))) if any(n in ("quality", "angle", "width") for n in fields) else None
        )
        return self.files[f].read_warped(i, tuple(fields), matrix, size, select=every)

    def object_rect(self, f: int, i: int, instance: int) -> np.ndarray | None:
        """The minimum-area rectangle (grasp convention) of object `instance` of sample i, None if absent."""
        key = (f, i, instance)
        if key not in self._rects:
            if len(self._rects) >= _RECTS:
                self._rects.clear()
            mask = self.read(f, i, ("instance_mask",))["instance_mask"] == instance if instance >= 1 else None
            self._rects[key] = min_area_rect(mask) if mask is not None and mask.any() else None
        return self._rects[key]


def crop_matrix(cx: float, cy: float, side: float, size: int, angle_deg: float = 0.0) -> np.ndarray:
    """Source -> crop map of a square of `side` px centred on (cx, cy), rotated by angle_deg, scaled to size."""
    return rotation(angle_deg, (cx, cy), scale=size / side, to=centre_of((size, size)))


def rgb_tensor(rgb: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 -> (3, H, W) float32, normalised."""
    x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float().div_(255.0)
    return x.sub_(RGB_MEAN).div_(RGB_STD)

