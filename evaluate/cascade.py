"""The cascade at inference: RGB-D in, one grasp G = (u, v, h, theta, Q) per detected object out, best first.

0. The support is fitted to the depth image itself (train.data.height, graspdata.support): every network reads
   its height channel from it.
1. Mask R-CNN finds the objects (or `detector="oracle"`: the ground-truth instance masks) on the image fitted
   inside its training box, aspect ratio kept; each object's rectangle is its mask's minimum-area rectangle
   (closing across the short side).
2. Q-Net scores the height crop around each object's rectangle (the crop its training used); the
   heat map is smoothed (Gaussian, `q_sigma`) and the grasp point is its best pixel on the object's mask
   eroded by `point_margin` crop pixels, Q the unsmoothed score there (`point="centre"`: the rectangle's
   centre instead, Q read there). Its opening channel, where the bundle has one, gives the opening there.
3. Y-Net classifies the RGB crop centred on that point, at the scale of its training crops, into 180 angle bins
   (`order="object-crop"`: the paper's order, the crop of the whole object's rectangle; `angle="sampling"`:
   every candidate angle scored by its own forward pass, the paper's sampling-evaluation baseline).
4. The grasp is finished by evaluate.grasps.complete (centre on the chord, opening, jaw, fingertip depth h:
   metric with K; without K the opening is Q-Net's and the jaw the training grasps' median ratio of it)
   and, given the camera K and pose, placed in the world (the paper's eq. 9).
Steps 2-4 run on candidates: a few Q-Net peaks per object times a few Y-Net modes, ranked by Q times the mode's
probability; an object's grasp is the first whose fingers can come down (evaluate.grasps.fingers_clear).
Every network runs once per image on the batch of its objects' candidates. docs/evaluate.md describes each step.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from evaluate.grasps import PlanarGrasp, complete, fingers_clear
from graspdata.errors import GraspDataError
from graspdata.labels import fill_depth
from graspdata.masks import min_area_rect
from graspdata.render import warp
from graspdata.sim.camera import Camera
from graspdata.sim.planar import planar_to_pose
from graspdata.support import Support
from graspdata.threads import one_blas_thread
from train.bundle import Bundle
from train.data.detector import detector_image, fit_size, reads_height, reads_rgb
from train.data.height import HEIGHT_RULE, crop_height, flattened, height_image, image_support
from train.data.qnet import object_crop_side, opening_unit, qnet_input
from train.data.reader import crop_matrix, rgb_tensor
from train.data.ynet import crop_side
from train.tasks.qnet import JAW_RATIO


def proposal_keys(proposals: int) -> dict[str, int]:
    """The detector config keys that make it keep `proposals` region proposals at inference (0: none)."""
    if proposals < 0:
        raise ValueError(f"proposals must be >= 0, not {proposals}")
    return (
        {"rpn_pre_nms_top_n_test": proposals, "rpn_post_nms_top_n_test": proposals} if proposals > 0 else {}
    )


def first_look(config: Any, proposals: int) -> list[int]:
    """The region proposals a detector (its bundle's `config`) keeps at the first look: per FPN level before NMS,
    and per image after it. `proposals` (the cascade's option) for both, or where that is 0 its bundle's own
    rpn_pre_nms_top_n_test and rpn_post_nms_top_n_test."""
    if proposals:
        return [proposals, proposals]
    return [int(config.rpn_pre_nms_top_n_test), int(config.rpn_post_nms_top_n_test)]


def hole_filled(depth: np.ndarray) -> np.ndarray:
    """The depth with holes inpainted as the converters fill them (graspdata.labels.fill_depth)."""
    return fill_depth(depth) if not np.isfinite(depth).all() else np.asarray(depth, np.float32)


STAGES = ("preprocess", "detector", "qnet", "ynet", "postprocess")
RING = (5, 25)  # px: the ring around a detection that must show the support (stands_on_support)
SUPPORT_BAND = 0.015  # m: a pixel this close to the support is support
# torchvision's own box score threshold: a fallback_score of it keeps the likeliest detection at all
ANY_SCORE = 0.05
# torchvision's own region proposals per image at inference (rpn_pre_nms_top_n_test per level, and after NMS)
PROPOSALS = 1000
Point = tuple[float, float, float, float]  # (u, v, Q, opening px; NaN without an opening channel)
Mode = tuple[float, float]  # (theta, p): a candidate angle and Y-Net's probability around it


@dataclass(frozen=True)
class CascadeOptions:
    detector: str = "model"  # "oracle": ground-truth instance masks instead of Mask R-CNN
    point: str = "qnet"  # "centre": the rectangle's centre instead of Q-Net's best pixel
    angle: str = "ynet"  # "sampling": candidate angles scored one by one
    order: str = "point-first"  # "object-crop": Y-Net sees the object rectangle's crop (the paper's order)
    score_threshold: float = 0.5  # detections below are dropped
    # region proposals the detector keeps per image, before NMS per level and after it (0: its bundle's own rpn_*_test)
    proposals: int = 0
    # where that keeps no object, the detector looks again with this many (0: never): on Cornell the board's edges
    # and the wall behind it take the presets' 300 and 100, and none is left on the object (docs/crossval.md)
    second_look: int = PROPOSALS
    # when no detection above score_threshold is kept (its size and support ring checked), the likeliest one scoring
    # at least this that passes them is (0: none): for images known to show an object (docs/evaluate.md)
    fallback_score: float = 0.0
    min_pixels: int = 20  # objects with smaller masks are dropped
    support_ring: float = 0.2  # a detection is an object when this share of the ring around it is support
    sampling_step: float = 5.0  # degrees between the sampling baseline's candidates
    q_sigma: float = 2.0  # Gaussian smoothing of Q-Net's map before its peak is taken, crop pixels (0: none)
    point_margin: int = 4  # the point keeps this many crop pixels inside the mask (where the mask allows)
    points_per_object: int = 6  # Q-Net peaks tried per object (step 4), at least peak_spacing crop px apart
    angles_per_point: int = 4  # Y-Net modes tried per point, at least 15 degrees apart
    peak_spacing: int = 8
    collision_check: bool = True  # an object's grasp is its best candidate whose fingers can descend

    def __post_init__(self) -> None:
        for count in (self.proposals, self.second_look):  # refuse negative counts
            proposal_keys(count)


@dataclass
class DetectedObject:
    mask: np.ndarray  # (H, W) bool
    rect: np.ndarray  # (5,) minimum-area rectangle, grasp convention
    score: float  # detector score (1 for the oracle)


@dataclass
class Stopwatch:
    """Milliseconds per stage of the last call."""

    ms: dict[str, float] = field(default_factory=dict)

    @contextlib.contextmanager
    def stage(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.ms[name] = self.ms.get(name, 0.0) + 1000 * (time.perf_counter() - start)


class Cascade:
    """The three networks of a cascade bundle and the options of one analysis; call it on RGB-D images."""

    def __init__(
        self, bundle: Bundle, device: str | torch.device = "cpu", options: CascadeOptions | None = None
    ):
        one_blas_thread()  # numpy's idle BLAS workers would take cores from torch (graspdata/threads.py)
        self.device = torch.device(device)
        self.options = options or CascadeOptions()
        self.bundle = bundle
        self.detector = (
            bundle.model(
                "detector", self.device, channels_last=True, inference=proposal_keys(self.options.proposals)
            )
            if self.options.detector == "model"
            else None
        )
        self._second: nn.Module | None = None  # built at the first second look (`second`)
        self.looks_again = self._sees_more()  # whether a second look is taken where the first keeps nothing
        if self.detector is not None:
            self._skip_low_masks(self.detector)
        self.ynet, self.qnet = (bundle.model(n, self.device, channels_last=True) for n in ("ynet", "qnet"))
        self.det_conv, self.y_conv = bundle.conventions("detector"), bundle.conventions("ynet")
        self.q_conv = bundle.conventions("qnet")
        check_height_rule(bundle, ("detector", "qnet") if self.detector is not None else ("qnet",))
        self.watch = Stopwatch()
        self.support: Support | None = None  # the last call's support (train.data.height)
        self.height: np.ndarray = np.zeros((0, 0), np.float32)  # and the height map it gives
        self.candidates: list[list[tuple]] = []  # the last call's ranked candidates per object (`ranked`)
        self.looked_again = False  # whether the last call's detector took its second look
        self._finishing: tuple = ([], None, None)  # the last call's objects, finishing depth and focal length
        self.heatmaps: list[
            tuple[np.ndarray, np.ndarray]
        ] = []  # the last call's Q-Net maps and crop matrices

    @classmethod
    def from_bundle(
        cls, path: str | Path, device: str | torch.device = "cpu", options: CascadeOptions | None = None
    ) -> Cascade:
        return cls(Bundle(path), device, options)

    @torch.no_grad()
    def __call__(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray | None = None,
        pose: np.ndarray | None = None,
        instance_mask: np.ndarray | None = None,
        filled: np.ndarray | None = None,
        region: np.ndarray | None = None,
        depth_kind: str = "camera_z",
    ) -> list[PlanarGrasp]:
        """Grasps, best Q first, for an (H, W, 3) uint8 image and its (H, W) depth in metres (NaN = missing).

        `instance_mask` (H, W) is needed only by the oracle detector. With K (3x3) the grasps carry metric
        openings; with K and the camera-to-world pose (4x4) also the gripper pose in the world. `filled` is the
        hole-filled depth when the caller has it (a unified file's depth_filled); else it is made here.
        `region` (H, W) bool, a user's selection of the object wanted: every detection is cut to it.
        `depth_kind`: camera_z or range (a unified file's attribute).
        """
        self.watch = Stopwatch()
        self.candidates, self.heatmaps = [], []
        with self.watch.stage("preprocess"):
            filled = self.fit(depth, K, depth_kind, filled)
        with self.watch.stage("detector"):
            objects = self.detected = self.objects(rgb, filled, instance_mask, region)
        if not objects:
            return []
        with self.watch.stage("qnet"):
            points = self.point_candidates(filled, objects)
        with self.watch.stage("ynet"):
            angles = self.angle_candidates(rgb, objects, points)
        with self.watch.stage("postprocess"):
            grasps = self._finish(objects, points, angles, depth, K, pose)
        return grasps

    def fit(
        self,
        depth: np.ndarray,
        K: np.ndarray | None = None,
        depth_kind: str = "camera_z",
        filled: np.ndarray | None = None,
    ) -> np.ndarray:
        """Fit the image's support (which objects, point_candidates and angles then read) and return the
        hole-filled depth (`filled` when the caller has it)."""
        self.support = image_support(depth, K, depth_kind)
        filled = hole_filled(depth) if filled is None else filled
        self.height = height_image(self.support, filled)
        return filled

    def objects(
        self,
        rgb: np.ndarray,
        filled: np.ndarray,
        instance_mask: np.ndarray | None,
        region: np.ndarray | None = None,
    ) -> list[DetectedObject]:
        """The objects of the image: the detector's (above the score threshold, from a second look with more
        proposals where the first keeps none, or with `fallback_score` its likeliest one where none above is
        kept) or the oracle's, each cut to `region` when one is given."""
        o = self.options
        if self.detector is None:
            if instance_mask is None:
                raise ValueError("the oracle detector needs the instance mask")
            masks = [(instance_mask == k, 1.0) for k in np.unique(instance_mask) if k > 0]
        else:
            masks = self._detect(rgb, filled)

        def usable(mask: np.ndarray) -> bool:  # large enough, and standing on the support (the detector's)
            return bool(mask.sum() >= o.min_pixels) and (
                self.detector is None or self.stands_on_support(mask)
            )

        def cut(found: list[tuple[np.ndarray, float]]) -> list[tuple[np.ndarray, float]]:
            return found if region is None else [(mask & region, score) for mask, score in found]

        def kept(found: list[tuple[np.ndarray, float]]) -> list[tuple[np.ndarray, float]]:
            return [(mask, score) for mask, score in found if score >= o.score_threshold and usable(mask)]

        masks = cut(masks)
        out = kept(masks)
        self.looked_again = not out and self.looks_again
        if self.looked_again:
            again = cut(self._look_again(rgb, filled))
            out, masks = kept(again), masks + again  # the fallback ranks both looks' detections
        if not out and o.fallback_score > 0:  # none kept above the threshold: the likeliest above the floor
            ranked = sorted(
                (d for d in masks if o.fallback_score <= d[1] < o.score_threshold), key=lambda d: -d[1]
            )
            out = next(([d] for d in ranked if usable(d[0])), [])
        return [DetectedObject(mask, min_area_rect(mask), float(score)) for mask, score in out]

    def stands_on_support(self, mask: np.ndarray) -> bool:
        """Whether at least `support_ring` of the ring 5-25 px around a detection lies on the fitted support
        (within SUPPORT_BAND of it): objects stand on the table, walls and things beyond its edge do not. True
        without a support."""
        if self.support is None or self.options.support_ring <= 0:
            return True
        m = mask.astype(np.uint8)
        x, y, w, h = cv2.boundingRect(
            m
        )  # the ring lies within RING[1] of the mask's box: work on that window
        window = np.s_[max(y - RING[1], 0) : y + h + RING[1], max(x - RING[1], 0) : x + w + RING[1]]
        m = m[window]
        ring = cv2.dilate(m, _square(RING[1])).astype(bool) & ~cv2.dilate(m, _square(RING[0])).astype(bool)
        if not ring.any():
            return True
        return float(np.mean(np.abs(self.height[window][ring]) < SUPPORT_BAND)) >= self.options.support_ring

    def _skip_low_masks(self, net: nn.Module) -> None:
        """Below the threshold (or the fallback's floor) a detection is dropped: Mask R-CNN makes no mask for it."""
        floor = self.options.fallback_score or self.options.score_threshold
        net.roi_heads.score_thresh = max(net.roi_heads.score_thresh, min(floor, self.options.score_threshold))

    def _sees_more(self) -> bool:
        """Whether a second look would see more: `second_look` proposals above the first look's, before NMS or
        after it (a bundle trained with torchvision's 1000 already keeps them)."""
        if self.detector is None or self.options.second_look <= 0:
            return False
        return self.options.second_look > min(
            first_look(self.bundle.config("detector"), self.options.proposals)
        )

    def second(self) -> nn.Module:
        """The detector with the second look's proposals: the same weights, built once when first needed."""
        if self._second is None:
            keys = proposal_keys(self.options.second_look)
            self._second = self.bundle.model("detector", self.device, channels_last=True, inference=keys)
            self._skip_low_masks(self._second)
        return self._second

    def _detect(self, rgb: np.ndarray, filled: np.ndarray) -> list[tuple[np.ndarray, float]]:
        return self._run(self.detector, rgb, filled)

    def _look_again(self, rgb: np.ndarray, filled: np.ndarray) -> list[tuple[np.ndarray, float]]:
        return self._run(self.second(), rgb, filled)

    def _run(self, net: nn.Module, rgb: np.ndarray, filled: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """(mask, score) of every detection of `net` on the image, masks at the image's size."""
        h, w = rgb.shape[:2]
        size = fit_size((h, w), self.det_conv.get("image_size") or None)
        small_rgb = (
            cv2.resize(rgb, (size[1], size[0]), interpolation=cv2.INTER_AREA) if size != (h, w) else rgb
        )
        height = None
        if reads_height(self.det_conv):
            small = (
                cv2.resize(filled, (size[1], size[0]), interpolation=cv2.INTER_AREA)
                if size != (h, w)
                else filled
            )
            height = height_image(self.support, small)
        x = detector_image(small_rgb if reads_rgb(self.det_conv) else None, height)
        out = net([x.to(self.device)])[0]
        if not len(out["scores"]):
            return []
        soft = out["masks"].float()[:, 0]  # pasted at the detector's input size
        if size != (h, w):
            soft = F.interpolate(soft[:, None], size=(h, w), mode="bilinear", align_corners=False)[:, 0]
        masks = (soft >= self.det_conv.get("mask_threshold", 0.5)).cpu().numpy()
        return list(zip(masks, out["scores"].cpu().tolist(), strict=True))

    def _q_crop(self, obj: DetectedObject) -> tuple[np.ndarray, int]:
        c = self.q_conv
        side = object_crop_side(obj.rect, c["crop_margin"], c["crop_min"])
        return crop_matrix(obj.rect[0], obj.rect[1], side, c["crop_size"]), c["crop_size"]

    def _opening_unit(self, obj: DetectedObject) -> float:
        """Image pixels per unit of Q-Net's opening channel (bundles from before `opening_ref` read "crop")."""
        c = self.q_conv
        return opening_unit(obj.rect, c.get("opening_ref", "crop"), c["crop_margin"], c["crop_min"])

    def points(self, filled: np.ndarray, objects: list[DetectedObject]) -> list[Point]:
        """(u, v, Q) per object: Q-Net's best pixel on the object's mask (or the rectangle centre)."""
        return [c[0] for c in self.point_candidates(filled, objects)]

    def point_candidates(self, filled: np.ndarray, objects: list[DetectedObject]) -> list[list[Point]]:
        """Per object, up to points_per_object (u, v, Q, opening px), the best first (the centre alone for
        "centre")."""
        inputs, frames = [], []
        for obj in objects:
            matrix, size = self._q_crop(obj)
            d = warp("depth_filled", filled, matrix, (size, size))
            m = warp("instance_mask", obj.mask.astype(np.uint16), matrix, (size, size)) > 0
            height = crop_height(self.support, d, matrix)
            inputs.append(qnet_input(height, m if self.q_conv.get("input") == "depth+mask" else None))
            frames.append((matrix, m))
        out_maps = self.qnet(torch.stack(inputs).to(self.device)).float().cpu().numpy()
        pred = out_maps[:, 0]
        openings = out_maps[:, 1] if out_maps.shape[1] > 1 else np.full_like(pred, np.nan)
        self.heatmaps = [(q, matrix) for q, (matrix, _) in zip(pred, frames, strict=True)]
        out = []
        for obj, q, o, (matrix, m) in zip(objects, pred, openings, frames, strict=True):
            unit = self._opening_unit(obj)
            smooth = cv2.GaussianBlur(o, (0, 0), self.options.q_sigma) if self.options.q_sigma > 0 else o
            if self.options.point == "centre":
                cu, cv = matrix @ np.array([obj.rect[0], obj.rect[1], 1.0])
                k = int(np.clip(round(cv), 0, len(q) - 1)) * len(q) + int(np.clip(round(cu), 0, len(q) - 1))
                out.append(
                    [(float(obj.rect[0]), float(obj.rect[1]), float(q.flat[k]), float(smooth.flat[k] * unit))]
                )
                continue
            inverse = cv2.invertAffineTransform(matrix)
            found = []
            for k in self._peaks(q, m):
                u, v = inverse @ np.array([k % q.shape[1], k // q.shape[1], 1.0])
                found.append((float(u), float(v), float(q.flat[k]), float(smooth.flat[k] * unit)))
            out.append(found)
        return out

    def _peaks(self, q: np.ndarray, mask: np.ndarray) -> list[int]:
        """Flat indices of the smoothed map's best pixels on the eroded mask (the mask itself if erosion
        empties it, the whole crop for an empty mask), best first, each peak_spacing from the ones before."""
        o = self.options
        smooth = cv2.GaussianBlur(q, (0, 0), o.q_sigma) if o.q_sigma > 0 else q
        if o.point_margin > 0:
            side = 2 * o.point_margin + 1
            inner = cv2.erode(mask.astype(np.uint8), np.ones((side, side), np.uint8)) > 0
            mask = inner if inner.any() else mask
        score = np.where(mask if mask.any() else np.ones_like(mask), smooth, -np.inf)
        rows, cols = np.indices(q.shape)
        peaks: list[int] = []
        while len(peaks) < max(1, o.points_per_object) and np.isfinite(score).any():
            k = int(np.argmax(score))
            peaks.append(k)
            near = np.hypot(rows - k // q.shape[1], cols - k % q.shape[1]) < o.peak_spacing
            score[near] = -np.inf
        return peaks

    def _y_matrix(self, obj: DetectedObject, point: Point, angle: float = 0.0) -> np.ndarray:
        """The Y-Net crop at a point: its scale from the grasp as far as it is known ("grasp": Q-Net's
        opening there, else the object's short side, and the jaw ratio), or from the object ("object")."""
        c = self.y_conv
        u, v, _, opening = point
        width = opening if np.isfinite(opening) and opening > 0 else float(obj.rect[3])
        estimate = np.array(
            [u, v, obj.rect[2], width, width * float(self.q_conv.get("jaw_ratio", JAW_RATIO))]
        )
        side = crop_side(c["crop_scale"], c["crop_margin"], c["crop_min"], estimate, obj.rect)
        cu, cv = (obj.rect[0], obj.rect[1]) if self.options.order == "object-crop" else (u, v)
        return crop_matrix(cu, cv, side, c["crop_size"], angle)

    def _y_logits(self, rgb: np.ndarray, matrices: list[np.ndarray]) -> torch.Tensor:
        size = self.y_conv["crop_size"]
        crops = [rgb_tensor(warp("rgb", rgb, m, (size, size))) for m in matrices]
        return self.ynet(torch.stack(crops).to(self.device)).float()

    def angles(self, rgb: np.ndarray, objects: list[DetectedObject], points) -> list[float]:
        """theta per object: Y-Net's bin on the crop at the grasp point, or the sampling baseline's best."""
        found = self.angle_candidates(rgb, objects, [[p] for p in points])
        return [options[0][0][0] for options in found]

    def angle_candidates(
        self, rgb: np.ndarray, objects: list[DetectedObject], points: list[list[Point]]
    ) -> list[list[list[Mode]]]:
        """Per object and point, up to angles_per_point (theta, p): Y-Net's modes, the likeliest first, p the
        probability within 7 degrees of the mode (the sampling baseline: its one best angle, p 1)."""
        pairs = [(o, p) for o, pts in zip(objects, points, strict=True) for p in pts]
        if self.options.angle == "sampling":
            flat = [[(self._sampled(rgb, o, p), 1.0)] for o, p in pairs]
        else:
            probs = self._y_logits(rgb, [self._y_matrix(o, p) for o, p in pairs]).softmax(1).cpu().numpy()
            masses = window_mass(probs)
            flat = [
                angle_modes(p, self.options.angles_per_point, mass=m)
                for p, m in zip(probs, masses, strict=True)
            ]
        out, k = [], 0
        for pts in points:
            out.append(flat[k : k + len(pts)])
            k += len(pts)
        return out

    def _sampled(self, rgb: np.ndarray, obj: DetectedObject, point: Point) -> float:
        """The candidate angle a whose crop, turned by -a, Y-Net finds most likely to be at bin 0 (every
        candidate's crop in one batch, as Y-Net's own crops are)."""
        candidates = np.arange(0.0, 180.0, self.options.sampling_step)
        crops = [self._y_matrix(obj, point, -a) for a in candidates]
        scores = self._y_logits(rgb, crops).softmax(1)[:, 0].cpu().numpy()
        return float(np.deg2rad(candidates[int(np.argmax(scores))]))

    def _finish(self, objects, points, angles, depth, K, pose) -> list[PlanarGrasp]:
        focal = float((K[0, 0] + K[1, 1]) / 2) if K is not None and np.isfinite(K).all() else None
        camera = None
        if focal and pose is not None and np.isfinite(pose).all():
            camera = Camera(
                np.asarray(K, np.float64), np.asarray(pose, np.float64), depth.shape[1], depth.shape[0]
            )
        grasps = []
        self.candidates = [ranked(pts, options) for pts, options in zip(points, angles, strict=True)]
        finishing = depth if focal else flattened(self.support, depth)  # without K: heights, not the ramp
        self._finishing = (objects, finishing, focal)
        for k, (obj, pts, options) in enumerate(zip(objects, points, angles, strict=True)):
            g = self.choose(obj, pts, options, finishing, focal)
            g.extra.update(object=k, detector_score=obj.score)
            if camera is not None:
                g.pose, _ = planar_to_pose(camera, g.u, g.v, g.depth, g.theta, g.opening)
            grasps.append(g)
        return sorted(grasps, key=lambda g: (not g.extra["clear"], -g.quality))

    def choose(
        self,
        obj: DetectedObject,
        pts: list[Point],
        options: list[list[Mode]],
        depth: np.ndarray,
        focal: float | None,
    ) -> PlanarGrasp:
        """The object's best candidate by Q times the angle's p whose fingers are clear (with collision_check;
        the best one if none is); Q stays the point's own score."""
        jaw_ratio = float(self.q_conv.get("jaw_ratio", JAW_RATIO))
        best: PlanarGrasp | None = None
        for tried, (_, u, v, q, theta, opening) in enumerate(ranked(pts, options), 1):
            g = complete(u, v, theta, obj.mask, depth, focal, quality=q, opening=opening, jaw_ratio=jaw_ratio)
            g.extra.update(clear=fingers_clear(g, depth, focal), tried=tried)
            if g.extra["clear"] or not self.options.collision_check:
                return g
            if best is None:
                best = g
        return best

    def alternatives(
        self, chosen: list[PlanarGrasp], count: int, centre_px: float = 4.0, angle_deg: float = 15.0
    ) -> list[PlanarGrasp]:
        """Up to `count` more grasps of the last call's objects: their other candidates, best Q x p first,
        each distinct from every grasp kept (centre `centre_px` or angle `angle_deg` apart); Q is the score."""
        objects, depth, focal = self._finishing
        jaw_ratio = float(self.q_conv.get("jaw_ratio", JAW_RATIO))
        pool = sorted(((c, k) for k, per in enumerate(self.candidates) for c in per), key=lambda t: -t[0][0])
        kept, out = list(chosen), []
        for (score, u, v, q, theta, opening), k in pool:
            if len(out) >= count:
                break
            obj = objects[k]
            g = complete(u, v, theta, obj.mask, depth, focal, quality=q, opening=opening, jaw_ratio=jaw_ratio)
            if any(_similar(g, other, centre_px, angle_deg) for other in kept):
                continue
            g.extra.update(clear=fingers_clear(g, depth, focal), object=k, detector_score=obj.score,
                           candidate_score=score)  # fmt: skip
            kept.append(g)
            out.append(g)
        return out


def _similar(a: PlanarGrasp, b: PlanarGrasp, centre_px: float, angle_deg: float) -> bool:
    """Whether two grasps are the same proposal: centres closer than centre_px and angles closer than angle_deg."""
    angle = abs(np.degrees(np.remainder(a.theta - b.theta + np.pi / 2, np.pi) - np.pi / 2))
    return bool(np.hypot(a.u - b.u, a.v - b.v) < centre_px and angle < angle_deg)


def _square(radius: int) -> np.ndarray:
    return np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)


def ranked(
    pts: list[Point], options: list[list[Mode]]
) -> list[tuple[float, float, float, float, float, float]]:
    """An object's candidates (score = Q x p, u, v, Q, theta, opening px), the best first."""
    found = (
        (q * p, u, v, q, theta, opening)
        for (u, v, q, opening), angles in zip(pts, options, strict=True)
        for theta, p in angles
    )
    return sorted(found, key=lambda c: -c[0])


def check_height_rule(bundle: Bundle, networks: tuple[str, ...]) -> None:
    """Refuse a bundle whose networks read another height channel than this graspkit makes."""
    for name in networks:
        rule = bundle.conventions(name).get("height_rule")
        if rule != HEIGHT_RULE:
            raise GraspDataError(
                f"the {name} network was trained on another height channel ({rule or 'the median rule'}) than "
                f"this graspkit makes ({HEIGHT_RULE}); retrain it (docs/geometry.md)",
                bundle.path,
            )


def window_mass(probs: np.ndarray, window: int = 7) -> np.ndarray:
    """The probability within `window` bins of each bin, circularly along the last axis (of one distribution or
    of a batch at once)."""
    return sum(np.roll(probs, s, axis=-1) for s in range(-window, window + 1))


def angle_modes(
    probs: np.ndarray, count: int, spacing: int = 15, window: int = 7, mass: np.ndarray | None = None
) -> list[Mode]:
    """Up to `count` (theta, mass) of a 180-bin distribution: the most likely bins at least `spacing` bins apart
    (circularly), each with the probability within `window` bins of it (`mass`: window_mass, when known)."""
    n = len(probs)
    mass = window_mass(probs, window) if mass is None else mass
    free = np.ones(n, bool)
    out = []
    for _ in range(max(1, count)):
        k = int(np.argmax(np.where(free, probs, -np.inf)))
        out.append((float(np.deg2rad(k * 180.0 / n)), float(mass[k])))
        gap = np.abs((np.arange(n) - k + n // 2) % n - n // 2)
        free &= gap >= spacing
        if not free.any():
            break
    return out
