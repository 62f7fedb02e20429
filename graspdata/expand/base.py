"""Base images and the rotated outputs made from them; shared by both schemes and both writers.

A scheme turns each source sample into a base (the pre-rotation image: the source itself, or its centred
crop) and the base into outputs (one per rotation, or per grasp and rotation). An output is fully described
by its base and one affine map, so the materialised writer and the lazy reader render it with the same call.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graspdata.expand.transform import move_camera
from graspdata.render import WARPED_FIELDS, carry_grasps, compose, render
from graspdata.sample import Grasps, Sample


@dataclass
class Output:
    """One rotated sample: its id, rotation (degrees) and the map from base pixels to output pixels."""

    id: str
    rotation: float
    matrix: np.ndarray  # (2, 3) float64, base -> output
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    select: np.ndarray | None = None  # which of the base's grasps it carries (None: all)


@dataclass
class Base:
    """A pre-rotation image of one source sample, with the grasps to carry into its outputs."""

    source: Sample
    source_index: int
    images: dict[str, np.ndarray]  # WARPED_FIELDS in base pixels
    to_base: np.ndarray  # (2, 3) source -> base
    grasps: Grasps  # source rectangles, in source pixels
    outputs: list[Output]
    keep_outside: bool = False  # keep rectangles that leave the frame (a Y-Net crop keeps its one)

    @property
    def size(self) -> tuple[int, int]:
        return self.images["rgb"].shape[:2]


def images_of(base: Base, out: Output, size: tuple[int, int]) -> dict[str, np.ndarray]:
    """The rotated image fields of one output (lazy and on-the-fly reads render the same way)."""
    return render(
        lambda name, rows, cols: base.images[name][rows, cols], WARPED_FIELDS, out.matrix, size, base.size
    )


def skeleton(base: Base, out: Output, size: tuple[int, int]) -> tuple[Sample, int]:
    """The output sample without its images (ids, grasps, camera, extras) and how many grasps left the frame."""
    src = base.source
    full = compose(out.matrix, base.to_base)
    grasps = base.grasps if out.select is None else base.grasps.select(out.select)
    grasps, dropped = carry_grasps(grasps, full, size, base.keep_outside)
    camera_K, camera_pose = move_camera(src.camera_K, src.camera_pose, full)
    extra = {
        "rotation": np.float32(out.rotation),
        "source_index": np.int64(base.source_index),
        **out.extra,
    }
    sample = Sample(
        id=out.id,
        rgb=None,
        depth=None,
        grasps=grasps,
        object_id=src.object_id,
        source=src.source,
        camera_K=camera_K,
        camera_pose=camera_pose,
        extra=extra,
    )
    return sample, dropped


def materialise(base: Base, out: Output, size: tuple[int, int], quality_mode: str) -> tuple[Sample, int]:
    """The complete output sample: skeleton, rotated images and label maps recomputed from its grasps."""
    sample, dropped = skeleton(base, out, size)
    images = images_of(base, out, size)
    for name in WARPED_FIELDS:
        setattr(sample, name, images[name])
    return sample.complete(quality_mode), dropped


def rotations(step: float, span: float) -> list[float]:
    """Angles 0, step, 2*step, ... below span (degrees)."""
    if not step > 0:
        raise ValueError("the rotation step must be positive")
    count = int(np.ceil(span / step - 1e-9))
    return [round(k * step, 6) for k in range(count)]


def tag(angle: float) -> str:
    """The id suffix of a rotation: r000, r005, r002.5."""
    whole, frac = divmod(angle, 1)
    return f"r{int(whole):03d}" + (f"{frac:.6g}"[1:] if frac else "")
