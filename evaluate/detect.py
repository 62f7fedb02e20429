"""A bundle on a user's own RGB-D image, with nothing converted first: ranked grasps (JSON) and an overlay PNG.

The RGB is any image OpenCV reads; the depth a float TIFF or .npy in metres, or an integer image (16-bit PNG,
TIFF or .npy) in `depth_scale` metres per unit (millimetres by default); zero, negative and non-finite depths
are missing. With the intrinsics K the grasps carry metric openings and the support is a plane in camera
coordinates; without them everything is in pixels (docs/geometry.md). The overlay shows the picked grasp,
the other candidates, the Q map and the height channel the networks read.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import tifffile

from evaluate.cascade import Cascade, hole_filled
from evaluate.grasps import PlanarGrasp
from evaluate.peers import Peer
from evaluate.report.overlay import overlay_figure
from evaluate.report.qmaps import QMaps, in_image
from graspdata.atomic import temporary_path, write_text
from graspdata.errors import GraspDataError
from train.bundle import Bundle
from train.data.height import height_image, image_support

DEPTH_KINDS = ("camera_z", "range")
TOO_FAR = 20.0  # m: a median depth beyond this is a depth in other units


@dataclass
class Image:
    """A user's RGB-D frame: (H, W, 3) uint8 RGB, (H, W) float32 depth in metres (NaN = missing), K or None."""

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray | None
    depth_kind: str = "camera_z"


def read_rgb(path: Path) -> np.ndarray:
    if not path.is_file():
        raise GraspDataError("no such RGB image", path)
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise GraspDataError("not an image OpenCV can read", path)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _load_depth(path: Path) -> np.ndarray:
    if not path.is_file():
        raise GraspDataError("no such depth image", path)
    try:
        if path.suffix.lower() == ".npy":
            return np.load(path, allow_pickle=False)
        if path.suffix.lower() in (".tif", ".tiff"):
            return tifffile.imread(path)
    except (OSError, ValueError, tifffile.TiffFileError) as exc:
        raise GraspDataError(f"unreadable depth ({str(exc).splitlines()[0]})", path) from None
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise GraspDataError("not a depth image (.tiff, .npy or a 16-bit PNG)", path)
    return image


def read_depth(path: Path, scale: float = 0.001) -> np.ndarray:
    """(H, W) float32 metres, NaN where missing; integer images are multiplied by `scale`."""
    raw = np.asarray(_load_depth(path))
    if raw.ndim == 3 and raw.shape[2] == 1:
        raw = raw[..., 0]
    if raw.ndim != 2 or not np.issubdtype(raw.dtype, np.number):
        raise GraspDataError(f"depth must be one channel of numbers, not {raw.dtype} {raw.shape}", path)
    if raw.dtype == np.uint8:  # 256 levels: a visualisation of depth, not a measurement of it
        raise GraspDataError(
            "8-bit depth holds no metric depth; give a 16-bit PNG, a float TIFF or .npy", path
        )
    depth = raw.astype(np.float32) * (np.float32(scale) if np.issubdtype(raw.dtype, np.integer) else 1)
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    if not np.isfinite(depth).any():
        raise GraspDataError("no valid depth pixel", path)
    if float(np.nanmedian(depth)) > TOO_FAR:
        raise GraspDataError(
            f"median depth {np.nanmedian(depth):.0f} m: not metres (float depth must be in metres; integer "
            "depth is scaled by --depth-scale)",
            path,
        )
    return depth


def parse_K(text: str | None) -> np.ndarray | None:
    """'fx,fy,cx,cy' -> 3x3 intrinsics (pixel centres at integers); None for None."""
    if text is None:
        return None
    try:
        fx, fy, cx, cy = (float(v) for v in text.split(","))
    except ValueError:
        raise GraspDataError(f"--K {text!r}: expected fx,fy,cx,cy") from None
    if fx <= 0 or fy <= 0:
        raise GraspDataError(f"--K {text!r}: focal lengths must be positive")
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def load(rgb: Path, depth: Path, K: str | None, depth_kind: str, scale: float) -> Image:
    image = Image(read_rgb(rgb), read_depth(depth, scale), parse_K(K), depth_kind)
    if image.rgb.shape[:2] != image.depth.shape:
        h, w = image.rgb.shape[:2]
        raise GraspDataError(
            f"depth is {image.depth.shape[0]}x{image.depth.shape[1]}, the RGB {h}x{w}", depth
        )
    return image


def _grasp_record(rank: int, g: PlanarGrasp) -> dict[str, Any]:
    record = {"rank": rank, "u": g.u, "v": g.v, "theta": g.theta, "theta_deg": float(np.degrees(g.theta)),
              "opening_px": g.opening, "jaw_px": g.jaw, "depth_m": g.depth, "quality": g.quality,
              "opening_m": g.opening_m}  # fmt: skip
    record.update({k: v for k, v in g.extra.items() if k in ("object", "detector_score", "clear", "tried")})
    return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in record.items()}


@dataclass
class Detected:
    """What one run found: the ranked grasps, per-object candidates (u, v, theta, opening), the Q maps in the
    image, the height map and the milliseconds per stage."""

    grasps: list[PlanarGrasp]
    candidates: list[list[tuple[float, float, float, float]]]
    quality: np.ndarray  # (H, W), NaN where no map reaches
    height: np.ndarray  # (H, W) m
    ms: dict[str, float]


def run_bundle(bundle: Bundle, image: Image, top: int, device: str = "cpu") -> Detected:
    """The cascade or peer of `bundle` on one image."""
    filled = hole_filled(image.depth)
    height = height_image(image_support(image.depth, image.K, image.depth_kind), filled)
    if bundle.kind == "generative":
        peer = Peer(bundle, device)
        grasps = peer(image.rgb, image.depth, image.K, top=top, filled=filled, depth_kind=image.depth_kind)
        quality = peer.maps(image.rgb, filled, height)[0]
        return Detected(grasps, [], quality, height, dict(peer.watch.ms))
    cascade = Cascade(bundle, device)
    grasps = cascade(image.rgb, image.depth, K=image.K, filled=filled, depth_kind=image.depth_kind)[:top]
    candidates = [[(c[1], c[2], c[4], c[5]) for c in per] for per in cascade.candidates]
    quality = in_image(QMaps(list(cascade.heatmaps), []), filled.shape)
    return Detected(grasps, candidates, quality, height, dict(cascade.watch.ms))


def write_outputs(out: Path, found: Detected, image: Image, about: dict[str, Any]) -> None:
    """OUT/grasps.json and OUT/overlay.png, written into a temporary folder renamed into place."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise GraspDataError("already exists; choose another -o", out)
    tmp = temporary_path(out)
    tmp.mkdir(parents=True)
    try:
        record = {**about, "K": None if image.K is None else image.K.tolist(), "depth_kind": image.depth_kind,
                  "ms": found.ms, "grasps": [_grasp_record(k, g) for k, g in enumerate(found.grasps, 1)]}  # fmt: skip
        write_text(tmp / "grasps.json", json.dumps(record, indent=2) + "\n")
        overlay_figure(image.rgb, found).savefig(tmp / "overlay.png", dpi=100)
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
