"""A peer's bundle (GG-CNN2- or GR-ConvNet-style) at inference: whole image in, ranked grasp rectangles out.

The fully convolutional net runs on the whole image (padded to a multiple of 8 by repeating the edge), its maps
are decoded by train.models.decode.decode_maps with the settings it was trained with, and each rectangle keeps
the peer's own opening. For execution, the fingertip depth follows the same rule as every other method
(evaluate.grasps), read under the rectangle since a peer has no object mask.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from evaluate.cascade import Stopwatch, check_height_rule, hole_filled
from evaluate.grasps import LABELS, PlanarGrasp, surface_of_window
from graspdata.sim.gripper import STROKE
from graspdata.threads import one_blas_thread
from train.bundle import Bundle
from train.data.generative import generative_input
from train.data.height import height_image, image_support
from train.models.decode import decode_maps

PAD = 8


class Peer:
    """A generative bundle's network; call it on RGB-D images."""

    def __init__(self, bundle: Bundle, device: str | torch.device = "cpu"):
        if bundle.kind != "generative":
            raise ValueError(f"{bundle.path} is a {bundle.kind} bundle, not a peer's")
        one_blas_thread()  # numpy's idle BLAS workers would take cores from torch (graspdata/threads.py)
        self.name = bundle.generative
        self.device = torch.device(device)
        self.net = bundle.model(self.name, self.device, channels_last=True)
        self.conv = bundle.conventions(self.name)
        if self.conv["input"] != "rgb":
            check_height_rule(bundle, (self.name,))
        self.watch = Stopwatch()

    @classmethod
    def from_bundle(cls, path: str | Path, device: str | torch.device = "cpu") -> Peer:
        return cls(Bundle(path), device)

    @torch.no_grad()
    def maps(self, rgb: np.ndarray, filled: np.ndarray, height: np.ndarray | None = None) -> list[np.ndarray]:
        """The four (H, W) output maps for one image (`height`: its height map, m; from `filled` if None)."""
        kind = self.conv["input"]
        if kind in ("depth", "rgbd") and height is None:
            height = height_image(image_support(filled), filled)
        x = generative_input(rgb if kind in ("rgb", "rgbd") else None, height if kind != "rgb" else None)
        h, w = x.shape[1:]
        x = F.pad(x[None], (0, -w % PAD, 0, -h % PAD), mode="replicate")
        return [m[0, 0, :h, :w].float().cpu().numpy() for m in self.net(x.to(self.device))]

    def __call__(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray | None = None,
        top: int = 1,
        filled: np.ndarray | None = None,
        depth_kind: str = "camera_z",
    ) -> list[PlanarGrasp]:
        """Up to `top` grasps, best first; with K their fingertip depth and metric opening."""
        self.watch = Stopwatch()
        with self.watch.stage("preprocess"):
            filled = hole_filled(depth) if filled is None else filled
            height = height_image(image_support(depth, K, depth_kind), filled)
        with self.watch.stage("network"):
            maps = self.maps(rgb, filled, height)
        with self.watch.stage("postprocess"):
            rects, scores, below = self._decode(maps, top)
            focal = float((K[0, 0] + K[1, 1]) / 2) if K is not None and np.isfinite(K).all() else None
            grasps = [_finish(r, float(s), depth, filled, focal) for r, s in zip(rects, scores, strict=True)]
            for g in grasps if below else ():  # counted by the trials' report (evaluate.sim.report)
                g.extra["below_threshold"] = True
            return grasps

    def _decode(self, maps: list[np.ndarray], top: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """The peaks above the peer's threshold; where there is none, its best peaks below it, and True (as the
        cascade looks again where its first look keeps no object; their own decoding finds no grasp there)."""
        c = self.conv
        for threshold in (c["peak_threshold"], -np.inf):
            rects, scores = decode_maps(*maps, width_scale=c["width_scale"], num_peaks=top,
                                        min_distance=c["min_distance"], threshold=threshold)  # fmt: skip
            if len(rects):
                break
        return rects, scores, threshold != c["peak_threshold"]


def _finish(
    rect: np.ndarray, score: float, depth: np.ndarray, filled: np.ndarray, focal: float | None
) -> PlanarGrasp:
    """The peer's rectangle with a fingertip depth read under it (as for every method) and its own opening."""
    cx, cy, theta, opening, jaw = (float(v) for v in rect)
    top, surface = surface_of_window(depth if np.isfinite(depth).any() else filled, rect)
    if not focal:
        return PlanarGrasp(cx, cy, theta, opening, jaw, top, score)
    tcp = min(top + LABELS.grasp_depth, surface - LABELS.table_clearance)
    opening_m = min(opening * top / focal, STROKE)
    return PlanarGrasp(cx, cy, theta, opening, jaw, tcp, score, opening_m=opening_m)
