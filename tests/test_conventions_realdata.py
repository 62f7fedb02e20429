"""The grasp conventions against real image content (../shared/realdata), not against their own assumptions.

Physically, a parallel gripper's fingers close from either side of the object: the two ends of the closing
axis (c +- opening / 2 along theta) lie off the object or on its edge, and the axis crosses it. The converted
files must put their fingers there, measurably more often than the other reading of the source would:
Jacquard's theta mirrored (its raw sign in our v-up-on-screen convention), or Cornell's corners read with
p1->p2 as the opening edge. The object masks come from the data: Jacquard's mask.png, and Cornell's
background subtraction against the shipped plate.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from graspdata.cli import main
from graspdata.format import GraspFile

pytestmark = pytest.mark.realdata

EDGE_PX = 2.0  # a finger this far inside the mask still sits on the object's edge (masks are not exact)


def fingers_off(mask: np.ndarray, params: np.ndarray) -> np.ndarray:
    """(M,) whether both ends of each rectangle's closing axis lie off the object (or within EDGE_PX)."""
    inside = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    cx, cy, theta, opening, _ = np.asarray(params, np.float64).T
    d = np.stack([np.cos(theta), -np.sin(theta)], axis=-1) * (opening / 2)[:, None]
    ends = np.stack([np.stack([cx, cy], -1) - d, np.stack([cx, cy], -1) + d], axis=1)  # (M, 2, 2) u, v
    return (_at(inside, ends) <= EDGE_PX).all(axis=1)


def axis_crosses(mask: np.ndarray, params: np.ndarray) -> np.ndarray:
    """(M,) whether the closing axis between the fingers passes over the object."""
    cx, cy, theta, opening, _ = np.asarray(params, np.float64).T
    t = np.linspace(-0.5, 0.5, 33)[None, :, None] * opening[:, None, None]
    points = np.stack([cx, cy], -1)[:, None] + t * np.stack([np.cos(theta), -np.sin(theta)], -1)[:, None]
    return (_at(mask.astype(np.float32), points) > 0).any(axis=1)


def _at(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """image at the nearest pixels of (..., 2) points (u, v); 0 outside the image."""
    u, v = np.rint(uv[..., 0]).astype(int), np.rint(uv[..., 1]).astype(int)
    h, w = image.shape
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    return np.where(ok, image[np.clip(v, 0, h - 1), np.clip(u, 0, w - 1)], 0)


def converted_grasps(path: Path) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(object mask, positive params, positive corners) of every sample of a unified file."""
    with GraspFile(path) as f:
        out = []
        for i in range(len(f)):
            g = f.grasps(i)
            mask = f.read(i, ("instance_mask",))["instance_mask"] > 0
            out.append(
                (mask, g.params[g.positive].astype(np.float64), g.corners[g.positive].astype(np.float64))
            )
        return out


@pytest.fixture(scope="module")
def jacquard(realdata: Path, tmp_path_factory) -> list:
    out = tmp_path_factory.mktemp("jq") / "jq.h5"
    assert main(["convert", "jacquard", str(realdata / "jacquard"), "-o", str(out), "--quiet"]) == 0
    return converted_grasps(out)


@pytest.fixture(scope="module")
def cornell(realdata: Path, tmp_path_factory) -> list:
    """The subset converted with every image mapped to the one shipped background plate (instance masks)."""
    src = tmp_path_factory.mktemp("cornell")
    (src / "01").symlink_to(realdata / "cornell/01")
    (src / "backgrounds").symlink_to(realdata / "cornell/backgrounds")
    numbers = sorted(p.name[3:7] for p in (realdata / "cornell/01").glob("pcd*r.png"))
    (src / "backgroundMapping.txt").write_text("".join(f"pcd{n} pcdb0002\n" for n in numbers))
    out = src / "cornell.h5"
    assert main(["convert", "cornell", str(src), "-o", str(out), "--quiet"]) == 0
    return converted_grasps(out)


def mirrored(params: np.ndarray) -> np.ndarray:
    """Jacquard's other reading: theta with the opposite sign (the raw value in our convention)."""
    out = params.copy()
    out[:, 2] = np.mod(-out[:, 2], np.pi)
    return out


def test_jacquard_fingers_land_beside_the_object(jacquard):
    ours, other, crosses = [], [], []
    for mask, params, _ in jacquard:
        params = np.unique(params[:, :4], axis=0)  # rows repeat x;y;theta;opening with other jaws
        params = np.column_stack([params, np.ones(len(params))])
        distinct = np.abs(np.sin(2 * params[:, 2])) > np.sin(np.deg2rad(20))  # the mirror is another axis
        ours.append(fingers_off(mask, params[distinct]))
        other.append(fingers_off(mask, mirrored(params[distinct])))
        crosses.append(axis_crosses(mask, params))
    ours, other, crosses = (np.concatenate(x) for x in (ours, other, crosses))
    assert len(ours) > 300
    assert ours.mean() > 0.75  # measured on the 20 samples: 0.82
    assert other.mean() < ours.mean() - 0.2  # mirrored: 0.53
    assert crosses.mean() > 0.95


def swapped(params: np.ndarray) -> np.ndarray:
    """Cornell's other reading: p1->p2 the opening edge, so the closing axis turns by 90 degrees."""
    out = params.copy()
    out[:, 2] = np.mod(out[:, 2] + np.pi / 2, np.pi)
    out[:, 3], out[:, 4] = params[:, 4], params[:, 3]
    return out


def test_cornell_fingers_land_beside_the_object(cornell):
    ours = np.concatenate([fingers_off(mask, params) for mask, params, _ in cornell])
    other = np.concatenate([fingers_off(mask, swapped(params)) for mask, params, _ in cornell])
    crosses = np.concatenate([axis_crosses(mask, params) for mask, params, _ in cornell])
    assert len(ours) > 80
    # measured: 0.59 against 0.06 (the rest are grasps on a rim, e.g. a shoe's collar, inside the filled mask)
    assert ours.mean() > 0.5 and other.mean() < 0.15
    assert crosses.mean() > 0.9


def edge_coverage(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M,) the share of object pixels along the segments a -> b."""
    t = np.linspace(0, 1, 41)[None, :, None]
    return (_at(mask.astype(np.float32), a[:, None] + t * (b - a)[:, None]) > 0).mean(axis=1)


def test_cornell_opening_edge_lies_across_the_object(cornell):
    """p0->p1 (and p2->p3) run across the object, the jaw edges p1->p2 and p3->p0 (the fingers) beside it."""
    across = []
    for mask, _, c in cornell:
        opening = edge_coverage(mask, c[:, 0], c[:, 1]) + edge_coverage(mask, c[:, 2], c[:, 3])
        jaw = edge_coverage(mask, c[:, 1], c[:, 2]) + edge_coverage(mask, c[:, 3], c[:, 0])
        across.append(opening > jaw)
    across = np.concatenate(across)
    assert len(across) > 80 and across.mean() > 0.8  # measured: 0.87; read from p1 on (p1->p2 opening): 0.02
