"""Any bundle as one predictor: RGB-D (and what the file knows of the scene) in, ranked PlanarGrasps out."""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path
from typing import Protocol

import numpy as np

from evaluate.cascade import Cascade, CascadeOptions
from evaluate.grasps import PlanarGrasp
from evaluate.peers import Peer
from graspdata.errors import GraspDataError
from train.bundle import Bundle


class Predictor(Protocol):
    """A method over one sample's arrays (evaluate.predict.sample_arrays: the file's fields and depth_kind)."""

    name: str
    options: dict

    def __call__(self, arrays: dict[str, np.ndarray], top: int) -> list[PlanarGrasp]: ...


class CascadePredictor:
    """The cascade on a sample's arrays (rgb, depth, depth_filled, camera_K, instance_mask for the oracle)."""

    def __init__(self, bundle: Bundle, options: CascadeOptions, device: str):
        self.name = "cascade" if options == CascadeOptions() else f"cascade[{describe(options)}]"
        self.options = asdict(options)
        self.cascade = Cascade(bundle, device, options)

    def __call__(self, arrays: dict[str, np.ndarray], top: int) -> list[PlanarGrasp]:
        grasps = self.cascade(
            arrays["rgb"],
            arrays["depth"],
            K=arrays.get("camera_K"),
            pose=arrays.get("camera_pose"),
            instance_mask=arrays.get("instance_mask"),
            filled=arrays.get("depth_filled"),
            depth_kind=str(arrays.get("depth_kind", "camera_z")),
        )
        return grasps[:top]


class PeerPredictor:
    def __init__(self, bundle: Bundle, device: str):
        self.peer = Peer(bundle, device)
        self.name = self.peer.name
        self.options = {}

    def __call__(self, arrays: dict[str, np.ndarray], top: int) -> list[PlanarGrasp]:
        return self.peer(
            arrays["rgb"],
            arrays["depth"],
            K=arrays.get("camera_K"),
            top=top,
            filled=arrays.get("depth_filled"),
            depth_kind=str(arrays.get("depth_kind", "camera_z")),
        )


def describe(options: CascadeOptions) -> str:
    """The options that differ from the full cascade, e.g. 'detector=oracle,point=centre'."""
    default = asdict(CascadeOptions())
    return ",".join(f"{k}={v}" for k, v in asdict(options).items() if default[k] != v)


_WARNED: set[Path] = set()  # the bundles warn_training has spoken about in this process (resolved paths)


def warn_training(bundle: Bundle) -> None:
    """Warn, once per bundle and process, about each network whose training run ended with a warning (a
    collapsed peer: train.engine); its grasps mean little. The grasp-eval commands call it where they load a
    bundle to grasp with (`grasp-eval sim` in its main process only, not in its workers)."""
    key = bundle.path.resolve()
    if key in _WARNED:
        return
    _WARNED.add(key)
    for line in bundle.training_warnings().values():
        print(f"grasp-eval: warning: {line}", file=sys.stderr)


def load_predictor(path: str | Path, options: CascadeOptions | None = None, device: str = "cpu") -> Predictor:
    """The predictor of a cascade bundle (with analysis options) or of a peer's bundle."""
    bundle = Bundle(path)
    if bundle.kind not in ("cascade", "generative"):
        raise GraspDataError(f"unknown bundle kind {bundle.kind!r}", path)
    if bundle.kind == "generative" and options is not None and options != CascadeOptions():
        raise GraspDataError(
            "cascade options (--detector, --point, --angle, --order) do not apply to a peer", path
        )
    warn_training(bundle)
    if bundle.kind == "cascade":
        return CascadePredictor(bundle, options or CascadeOptions(), device)
    return PeerPredictor(bundle, device)
