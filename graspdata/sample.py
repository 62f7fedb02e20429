"""In-memory records of one sample and its grasps, as converters produce them and readers return them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graspdata.geometry import angle_bin, corners_to_params, params_to_corners
from graspdata.labels import fill_depth, label_maps


@dataclass
class Grasps:
    """The grasp rectangles of one sample, columnar."""

    params: np.ndarray  # (M, 5) float32 cx, cy, theta, opening, jaw
    corners: np.ndarray  # (M, 4, 2) float32
    positive: np.ndarray  # (M,) bool
    instance: np.ndarray  # (M,) int32, -1 unknown
    score: np.ndarray  # (M,) float32

    def __len__(self) -> int:
        return len(self.params)

    @property
    def angle_bin(self) -> np.ndarray:
        return angle_bin(self.params[:, 2])

    @classmethod
    def empty(cls) -> Grasps:
        return cls.from_params(np.zeros((0, 5)), np.zeros(0, bool))

    @classmethod
    def from_params(
        cls,
        params: np.ndarray,
        positive: np.ndarray,
        instance: np.ndarray | None = None,
        score: np.ndarray | None = None,
    ) -> Grasps:
        """Rectangles given by parameters; corners are computed from them."""
        params = np.asarray(params, dtype=np.float64).reshape(-1, 5)
        return cls._build(params, params_to_corners(params), positive, instance, score)

    @classmethod
    def from_corners(
        cls,
        corners: np.ndarray,
        positive: np.ndarray,
        instance: np.ndarray | None = None,
        score: np.ndarray | None = None,
    ) -> Grasps:
        """Rectangles given by (source) corners, kept as they are; parameters are derived."""
        corners = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
        return cls._build(corners_to_params(corners), corners, positive, instance, score)

    @classmethod
    def _build(cls, params, corners, positive, instance, score) -> Grasps:
        m = len(params)
        positive = np.asarray(positive, dtype=bool).reshape(m)
        params = params.astype(np.float32)
        params[params[:, 2] >= np.float32(np.pi), 2] = 0.0  # a theta just below pi rounds up to float32(pi)
        return cls(
            params=params,
            corners=corners.astype(np.float32),
            positive=positive,
            instance=np.full(m, -1, np.int32) if instance is None else np.asarray(instance, np.int32),
            score=positive.astype(np.float32) if score is None else np.asarray(score, np.float32),
        )

    def select(self, keep: np.ndarray) -> Grasps:
        return Grasps(
            self.params[keep], self.corners[keep], self.positive[keep], self.instance[keep], self.score[keep]
        )

    @staticmethod
    def concat(parts: list[Grasps]) -> Grasps:
        if not parts:
            return Grasps.empty()
        return Grasps(*(np.concatenate([getattr(p, f) for p in parts]) for f in _GRASP_FIELDS))


_GRASP_FIELDS = ("params", "corners", "positive", "instance", "score")


@dataclass
class Sample:
    """One RGB-D image with its grasps and labels. Derived fields are filled by `complete()`."""

    id: str
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, NaN missing
    grasps: Grasps
    object_id: str = ""
    source: str = ""
    instance_mask: np.ndarray | None = None  # (H, W) uint16
    camera_K: np.ndarray | None = None  # (3, 3)
    camera_pose: np.ndarray | None = None  # (4, 4) camera-to-world
    depth_filled: np.ndarray | None = None
    quality: np.ndarray | None = None
    angle: np.ndarray | None = None
    width: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    chunks: dict[str, bytes] = field(default_factory=dict)  # pre-encoded image chunks (format.encode_images)

    @property
    def size(self) -> tuple[int, int]:
        return self.rgb.shape[0], self.rgb.shape[1]

    def complete(self, quality_mode: str = "full") -> Sample:
        """Fill the derived arrays: depth_filled, the label maps and unknown camera/mask placeholders."""
        h, w = self.size
        if self.depth_filled is None:
            self.depth_filled = fill_depth(self.depth)
        self.quality, self.angle, self.width = label_maps(
            self.grasps.params, self.grasps.positive, (h, w), quality_mode
        )
        if self.instance_mask is None:
            self.instance_mask = np.zeros((h, w), np.uint16)
        if self.camera_K is None:
            self.camera_K = np.full((3, 3), np.nan, np.float32)
        if self.camera_pose is None:
            self.camera_pose = np.full((4, 4), np.nan, np.float32)
        return self
