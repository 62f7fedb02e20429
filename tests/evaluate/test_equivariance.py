"""Scale equivariance of the cascade around its networks: an image resized by 0.5 and by 2 gets its grasp at the
scaled place, with the same angle, the opening scaled and the same rectangle-metric outcome.

The networks are stand-ins that are equivariant themselves (Q-Net: the crop's highest point, a fixed opening
fraction of the crop's side or of the object's short side, as its bundle's `opening_ref` says; Y-Net: across
the crop's dominant edge direction), so what is tested is everything around them: the support fit, the
detector's input, the crops, the opening and the finishing."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from torch import nn

from evaluate.cascade import Cascade, CascadeOptions
from graspdata.geometry import rect_match
from train.bundle import Bundle
from train.data.qnet import OBJECT_UNIT

H, W = 160, 200
BAR = ((100.0, 80.0), (70.0, 22.0), -30.0)  # cv2 rotated rect: centre, size, angle (deg, OpenCV's sense)


class HighestPoint(nn.Module):
    """Q-Net stand-in: quality = the crop's height over its maximum (the bar's middle); a constant opening
    channel."""

    def __init__(self, opening: float):
        super().__init__()
        self.opening = opening

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = x[:, :1].clamp(min=0)
        q = h / h.flatten(1).amax(1).clamp(min=1e-6)[:, None, None, None]
        return torch.cat([q, torch.full_like(q, self.opening)], 1)


OPENINGS = {
    "crop": 0.2,
    "object": 1.3 / OBJECT_UNIT,
}  # a share of the crop (1.5 x the bar's 70 px) or 1.3 widths


class AcrossTheEdges(nn.Module):
    """Y-Net stand-in: logits peaked at the crop's dominant gradient direction (our angle convention)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        grey = x.mean(1, keepdim=True)
        gx = grey[..., :, 1:] - grey[..., :, :-1]
        gy = grey[..., 1:, :] - grey[..., :-1, :]
        gx, gy = gx[..., :-1, :], gy[..., :, :-1]
        alpha = 0.5 * torch.atan2(2 * (gx * gy).sum((1, 2, 3)), (gx * gx - gy * gy).sum((1, 2, 3)))
        theta = torch.rad2deg(-alpha) % 180  # v points down: counter-clockwise on screen is -alpha
        bins = torch.arange(180.0)
        d = (bins[None] - theta[:, None]).remainder(180)
        d = torch.minimum(d, 180 - d)
        return -((d / 3.0) ** 2)


def scene() -> tuple[dict, np.ndarray]:
    """A dark bar on a light, slightly tilted table, its top 3 cm high at its middle and 2 cm at its ends;
    grasps across it."""
    rgb = np.full((H, W, 3), 200, np.uint8)
    mask = np.zeros((H, W), np.uint16)
    corners = cv2.boxPoints(BAR).astype(np.int32)
    cv2.fillPoly(mask, [corners], 1)
    rgb[mask > 0] = (40, 50, 60)
    v, u = np.indices((H, W), dtype=np.float64)
    table = 0.7 + 0.0002 * u + 0.0001 * v
    (cx, cy), _, angle = BAR
    along = (u - cx) * np.cos(np.deg2rad(angle)) + (v - cy) * np.sin(np.deg2rad(angle))
    depth = np.where(mask > 0, table - (0.03 - 0.01 * np.abs(along) / 35.0), table).astype(np.float32)
    across = np.deg2rad(-angle + 90) % np.pi  # the bar's short axis, our convention
    offsets = np.linspace(-25, 25, 6)
    d = np.array([np.cos(np.deg2rad(angle)), np.sin(np.deg2rad(angle))])
    truth = np.array([[cx + t * d[0], cy + t * d[1], across, 30.0, 15.0] for t in offsets])
    return {"rgb": rgb, "depth": depth, "mask": mask}, truth


def resized(image: dict, s: float) -> dict:
    size = (round(W * s), round(H * s))
    smooth = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    return {
        "rgb": cv2.resize(image["rgb"], size, interpolation=smooth),
        "depth": cv2.resize(image["depth"], size, interpolation=smooth),
        "mask": cv2.resize(image["mask"], size, interpolation=cv2.INTER_NEAREST_EXACT),
    }


def scaled(params: np.ndarray, s: float) -> np.ndarray:
    out = np.array(params, np.float64)
    out[:, [0, 1]] = (out[:, [0, 1]] + 0.5) * s - 0.5
    out[:, [3, 4]] *= s
    return out


@pytest.mark.parametrize("ref", list(OPENINGS))
@pytest.mark.parametrize("detector", ["oracle", "model"])
def test_resizing_by_half_and_double_scales_the_grasp(tiny, detector, ref, monkeypatch, one_thread):
    if detector == "model":  # Mask R-CNN runs on the image fitted into its box; the bar stands for its output
        real = Cascade._detect

        def detect(self, rgb, filled):
            real(self, rgb, filled)
            return [(rgb[..., 0] < 120, 1.0)]

        monkeypatch.setattr(Cascade, "_detect", detect)
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector=detector))
    cascade.qnet, cascade.ynet = HighestPoint(OPENINGS[ref]), AcrossTheEdges()
    cascade.y_conv = {**cascade.y_conv, "crop_scale": "grasp", "crop_min": 8}
    cascade.q_conv = {**cascade.q_conv, "crop_min": 8, "jaw_ratio": 0.5, "opening_ref": ref}
    image, truth = scene()
    first = cascade(image["rgb"], image["depth"], instance_mask=image["mask"])[0]
    assert rect_match(first.params, truth)  # the stand-ins find a true grasp at the original size
    for s in (0.5, 2.0):
        small = resized(image, s)
        g = cascade(small["rgb"], small["depth"], instance_mask=small["mask"])[0]
        centre = (np.array([first.u, first.v]) + 0.5) * s - 0.5
        assert np.hypot(g.u - centre[0], g.v - centre[1]) <= 1.0 + 0.05 * BAR[1][0] * s, s  # 5 % of the bar
        assert abs((g.theta - first.theta + np.pi / 2) % np.pi - np.pi / 2) <= np.deg2rad(4), s
        assert g.opening == pytest.approx(first.opening * s, rel=0.1), s
        assert g.jaw == pytest.approx(first.jaw * s, rel=0.1), s
        assert rect_match(g.params, scaled(truth, s)), s


@pytest.mark.parametrize("ref", ["crop", "object", None])
def test_the_opening_channel_is_read_in_the_bundles_unit(tiny, ref, one_thread):
    """None: a bundle from before `opening_ref`, read as "crop"."""
    cascade = Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(detector="oracle", q_sigma=0))
    cascade.qnet = HighestPoint(0.2)
    conventions = {k: v for k, v in cascade.q_conv.items() if k != "opening_ref"}
    cascade.q_conv = {**conventions, "crop_min": 8, **({"opening_ref": ref} if ref else {})}
    image, _ = scene()
    filled = cascade.fit(image["depth"])
    (obj,) = cascade.objects(image["rgb"], filled, image["mask"])
    ((best, *_),) = cascade.point_candidates(filled, [obj])
    short, long = sorted(obj.rect[3:5])
    unit = OBJECT_UNIT * short if ref == "object" else cascade.q_conv["crop_margin"] * long
    assert best[3] == pytest.approx(0.2 * unit, rel=1e-5)
