"""evaluate.cascade.Cascade on a hand-made scene: one grasp per object by Q, on the objects, each analysis
option, the world-frame grasp (the paper's eq. 9) against a hand computation, one forward pass per network."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import torch

import evaluate.cascade as cascade_module
from evaluate.cascade import PROPOSALS, STAGES, Cascade, CascadeOptions, first_look
from evaluate.grasps import LABELS
from graspdata.errors import GraspDataError
from graspdata.render import warp
from graspdata.sim.gripper import STROKE
from tests.evaluate.tinybundles import NETS, SIZE
from train.bundle import Bundle
from train.cli import main as train_main
from train.data.detector import HEIGHT_CLAMP
from train.data.height import HEIGHT_SCALE, height_tensor

pytestmark = pytest.mark.usefixtures("one_thread")

TABLE, TOP = 0.70, 0.60  # m: the table's and the objects' (flat) camera_z
RADIUS = 13
FX, FY, CX, CY = 400.0, 420.0, 63.5, 47.5  # 1.5 mm per px at the top: openings below the stroke


@dataclass
class Scene:
    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray  # 1: a disc, 2: an axis-aligned bar, 3: a speck below min_pixels
    K: np.ndarray
    pose: np.ndarray


def _scene() -> Scene:
    h, w = SIZE
    rgb = np.full((h, w, 3), 180, np.uint8)
    mask = np.zeros((h, w), np.uint16)
    cv2.circle(mask, (36, 48), RADIUS, 1, -1)
    mask[38:52, 80:110] = 2  # 30 x 14 px, centre (94.5, 44.5)
    mask[80:84, 120:124] = 3  # 16 px
    rgb[mask == 1] = (200, 60, 40)
    rgb[mask == 2] = (40, 160, 60)
    rgb[mask == 3] = (10, 10, 10)
    depth = np.where(mask > 0, TOP, TABLE).astype(np.float32)
    K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1]])
    yaw = np.deg2rad(30)
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    pose = np.eye(4)
    pose[:3, :3] = rz @ np.diag([1.0, -1.0, -1.0])  # looking straight down, turned 30 deg about world z
    pose[:3, 3] = (0.1, -0.05, 0.7)
    return Scene(rgb, depth, mask, K, pose)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return _scene()


def _cascade(tiny, **options) -> Cascade:
    return Cascade(Bundle(tiny.bundle), "cpu", CascadeOptions(**options))


def _count(module, calls: list[int]):
    """Record the batch size of every forward pass of `module`."""

    def hook(_module, inputs, _output):
        x = inputs[0]
        calls.append(len(x))

    return module.register_forward_hook(hook)


def test_oracle_gives_one_grasp_per_object_best_q_first_on_its_mask(tiny, scene):
    cascade = _cascade(tiny, detector="oracle")
    grasps = cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    assert len(grasps) == 2  # the 16 px speck is under min_pixels (20)
    assert [g.quality for g in grasps] == sorted((g.quality for g in grasps), reverse=True)
    assert sorted(g.extra["object"] for g in grasps) == [0, 1]
    assert [d.score for d in cascade.detected] == [1.0, 1.0]
    for g in grasps:
        k = g.extra["object"]
        near = cv2.dilate(cascade.detected[k].mask.astype(np.uint8), np.ones((3, 3), np.uint8))
        assert near[round(g.v), round(g.u)] and (scene.mask == k + 1).sum() == cascade.detected[k].mask.sum()
        assert 0 <= g.theta < np.pi and g.opening > 0 and g.jaw > 0
    assert set(cascade.watch.ms) == set(STAGES) and all(ms >= 0 for ms in cascade.watch.ms.values())


def _crop_masks(cascade: Cascade, k: int, margin: int) -> tuple[np.ndarray, np.ndarray]:
    """Object k's mask in its Q-Net crop, and that mask eroded by `margin` crop pixels."""
    size = cascade.q_conv["crop_size"]
    _, matrix = cascade.heatmaps[k]
    m = warp("instance_mask", cascade.detected[k].mask.astype(np.uint16), matrix, (size, size)) > 0
    side = 2 * margin + 1
    return m, cv2.erode(m.astype(np.uint8), np.ones((side, side), np.uint8)) > 0


def test_without_smoothing_or_margin_q_is_qnets_best_pixel_on_the_mask(tiny, scene):
    cascade = _cascade(tiny, detector="oracle", q_sigma=0.0, point_margin=0, points_per_object=1)
    grasps = cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    for g in grasps:
        q, _ = cascade.heatmaps[g.extra["object"]]
        on_mask, _ = _crop_masks(cascade, g.extra["object"], 0)
        assert g.quality == pytest.approx(float(q[on_mask].max()))


def test_the_point_keeps_its_margin_inside_the_mask_and_q_is_the_raw_score_there(tiny, scene):
    cascade = _cascade(tiny, detector="oracle")
    assert (cascade.options.q_sigma, cascade.options.point_margin) == (2.0, 4)  # docs/evaluate.md
    cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    with torch.no_grad():
        points = cascade.points(scene.depth, cascade.detected)
    for k, (u, v, quality, _) in enumerate(points):
        q, matrix = cascade.heatmaps[k]
        on_mask, inner = _crop_masks(cascade, k, 4)
        assert inner.any()  # both objects are wide enough for the margin
        col, row = np.rint(matrix @ np.array([u, v, 1.0])).astype(int)
        assert inner[row, col] and quality == pytest.approx(float(q[row, col]))
        assert quality <= q[on_mask].max()


def test_the_centre_point_is_the_rectangle_centre(tiny, scene):
    cascade = _cascade(tiny, detector="oracle", point="centre")
    grasps = cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    with torch.no_grad():
        points = cascade.points(scene.depth, cascade.detected)
    for obj, (u, v, *_) in zip(cascade.detected, points, strict=True):
        assert (u, v) == (float(obj.rect[0]), float(obj.rect[1]))
    assert cascade.detected[1].rect[:2] == pytest.approx([94.5, 44.5], abs=0.01)
    for g in grasps:  # both objects are symmetric: the chord's middle stays at the centre
        rect = cascade.detected[g.extra["object"]].rect
        assert np.hypot(g.u - rect[0], g.v - rect[1]) <= 1.0


def test_ynet_angles_are_whole_degrees_and_the_sampling_baseline_steps_of_5(tiny, scene):
    for angle, step in (("ynet", 1.0), ("sampling", 5.0)):
        cascade = _cascade(tiny, detector="oracle", angle=angle)
        grasps = cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
        assert len(grasps) == 2
        for g in grasps:
            assert 0 <= g.theta < np.pi
            steps = np.rad2deg(g.theta) / step
            assert steps == pytest.approx(round(steps), abs=1e-6)


def test_sampling_scores_every_candidate_angle_in_one_batch_per_point(tiny, scene):
    cascade = _cascade(tiny, detector="oracle", angle="sampling", points_per_object=1)
    calls: list[int] = []
    handle = _count(cascade.ynet, calls)
    cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    handle.remove()
    assert calls == [36, 36]  # 2 objects x one point, each point's 180 / 5 candidate crops in one batch


@pytest.mark.parametrize("order", ["point-first", "object-crop"])
def test_ynet_crops_centre_on_the_point_or_on_the_object(tiny, scene, monkeypatch, order):
    centres: list[tuple[float, float]] = []
    real = cascade_module.crop_matrix

    def recording(cu, cv, *args, **kwargs):
        centres.append((float(cu), float(cv)))
        return real(cu, cv, *args, **kwargs)

    monkeypatch.setattr(cascade_module, "crop_matrix", recording)
    cascade = _cascade(tiny, detector="oracle", order=order)
    grasps = cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    assert len(grasps) == 2
    q_crops, y_crops = centres[:2], centres[2:]
    rects = [(float(o.rect[0]), float(o.rect[1])) for o in cascade.detected]
    assert q_crops == rects  # Q-Net always sees the object's crop
    with torch.no_grad():
        found = cascade.point_candidates(scene.depth, cascade.detected)
    points = [(u, v) for pts in found for u, v, *_ in pts]
    per_point = [rect for rect, pts in zip(rects, found, strict=True) for _ in pts]
    assert y_crops == (per_point if order == "object-crop" else points)


def test_with_k_and_pose_the_world_grasp_is_the_back_projection_of_eq_9(tiny, scene):
    grasps = _cascade(tiny, detector="oracle")(
        scene.rgb, scene.depth, K=scene.K, pose=scene.pose, instance_mask=scene.mask
    )
    rot, t = scene.pose[:3, :3], scene.pose[:3, 3]
    focal = (FX + FY) / 2
    for g in grasps:
        # The fingertips reach grasp_depth below the flat top, well above the table.
        assert g.depth == pytest.approx(TOP + LABELS.grasp_depth, abs=1e-6)
        camera_point = np.array([(g.u - CX) * g.depth / FX, (g.v - CY) * g.depth / FY, g.depth])
        assert g.pose[:3, 3] == pytest.approx(rot @ camera_point + t, abs=1e-9)
        closing = np.array([np.cos(g.theta) / FX, -np.sin(g.theta) / FY, 0.0])
        x = rot @ (closing / np.linalg.norm(closing))
        z = rot[:, 2]  # the approach is the optical axis
        assert g.pose[:3, :3] == pytest.approx(np.stack([x, np.cross(z, x), z], axis=1), abs=1e-9)
        assert np.linalg.det(g.pose[:3, :3]) == pytest.approx(1.0) and g.pose[3].tolist() == [0, 0, 0, 1]
        assert z[2] == pytest.approx(-1.0)  # the camera looks down: the gripper approaches downwards
        # Opening: the chord in metres at the top's depth plus the margin, drawn in px at that depth.
        assert LABELS.margin < g.opening_m < STROKE
        assert g.opening_m == pytest.approx(g.opening * TOP / focal, rel=1e-6)
    disc = next(g for g in grasps if g.extra["object"] == 0)
    assert disc.opening_m <= (2 * RADIUS + 1) * TOP / focal + LABELS.margin + 1e-9


def test_without_pose_no_world_grasp_and_without_k_no_metric_opening(tiny, scene):
    cascade = _cascade(tiny, detector="oracle")
    with_k = cascade(scene.rgb, scene.depth, K=scene.K, instance_mask=scene.mask)
    assert all(g.pose is None and g.opening_m is not None for g in with_k)
    without = cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    assert all(g.pose is None and g.opening_m is None for g in without)
    unknown = np.full((3, 3), np.nan)
    nan_k = cascade(scene.rgb, scene.depth, K=unknown, pose=scene.pose, instance_mask=scene.mask)
    assert all(g.pose is None and g.opening_m is None for g in nan_k)


def test_each_network_runs_once_per_image_on_the_batch_of_its_objects(tiny, scene):
    cascade = _cascade(tiny, detector="oracle", peak_spacing=2)  # several peaks fit on every object
    qnet, ynet = [], []
    handles = [_count(cascade.qnet, qnet), _count(cascade.ynet, ynet)]
    cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    cascade(scene.rgb, scene.depth, instance_mask=scene.mask)
    for h in handles:
        h.remove()
    with torch.no_grad():
        points = sum(len(p) for p in cascade.point_candidates(scene.depth, cascade.detected))
    assert qnet == [2, 2]  # two images, two objects each
    assert ynet == [points, points] and points > 2  # one crop per candidate point, in one pass


def test_the_detector_runs_once_on_the_image_resized_to_its_training_size(tiny, scene):
    cascade = _cascade(tiny, score_threshold=0.0)
    sizes: list[tuple[int, ...]] = []

    def hook(_module, inputs, _output):
        sizes.extend(tuple(x.shape[-2:]) for x in inputs[0])

    handle = cascade.detector.register_forward_hook(hook)
    big = [cv2.resize(a, (256, 192), interpolation=cv2.INTER_NEAREST) for a in (scene.rgb, scene.depth)]
    grasps = cascade(*big)
    handle.remove()
    assert sizes == [SIZE]
    assert all(o.mask.shape == (192, 256) for o in cascade.detected)
    assert len(grasps) == len(cascade.detected)
    assert all(g.extra["detector_score"] >= 0.0 and 0 <= g.u < 256 and 0 <= g.v < 192 for g in grasps)


def test_detections_under_the_score_threshold_are_dropped(tiny, scene):
    cascade = _cascade(tiny, score_threshold=1.01)  # no score reaches it
    calls: list[int] = []
    handle = _count(cascade.qnet, calls)
    assert cascade(scene.rgb, scene.depth) == []
    handle.remove()
    assert cascade.detected == [] and calls == []


def test_with_a_fallback_score_the_likeliest_detection_is_kept_when_none_reaches_the_threshold(tiny, scene):
    def found(scores: tuple[float, ...], **options) -> list[float]:
        cascade = _cascade(tiny, support_ring=0.0, **options)
        detections = [(scene.mask == k, score) for k, score in enumerate(scores, 1)]
        cascade._detect = lambda rgb, filled: detections  # the detector's output, as given
        cascade._look_again = lambda rgb, filled: detections  # and the same again on a second look
        cascade(scene.rgb, scene.depth)
        return [o.score for o in cascade.detected]

    assert found((0.3, 0.45)) == []  # under the threshold of 0.5: nothing
    assert found((0.3, 0.45), fallback_score=0.2) == [0.45]  # one: the likeliest
    assert found((0.45, 0.3), fallback_score=0.2) == [0.45]  # whatever the detector's order
    assert found((0.3, 0.2, 0.45), fallback_score=0.1) == [
        0.3
    ]  # the likeliest, the 16 px speck, is too small
    assert found((0.1, 0.15), fallback_score=0.2) == []  # under the floor too
    assert found((0.3, 0.6), fallback_score=0.2) == [0.6]  # one reaches the threshold: no fallback
    assert found((0.6, 0.9), fallback_score=0.2) == [0.6, 0.9]  # the detector's order, as without a fallback
    for threshold, fallback, floor in ((0.7, 0.3, 0.3), (0.5, 0.01, 0.05), (0.5, 0.8, 0.5), (0.5, 0.0, 0.5)):
        net = _cascade(tiny, score_threshold=threshold, fallback_score=fallback).detector
        assert net.roi_heads.score_thresh == floor  # torchvision's own 0.05 at least, the threshold at most


def test_the_oracle_detector_without_an_instance_mask_is_an_error(tiny, scene):
    with pytest.raises(ValueError, match="instance mask"):
        _cascade(tiny, detector="oracle")(scene.rgb, scene.depth)


def test_depth_holes_are_filled_before_the_networks_see_them(tiny, scene):
    depth = scene.depth.copy()
    depth[::7, ::5] = np.nan
    cascade = _cascade(tiny, detector="oracle")
    grasps = cascade(scene.rgb, depth, K=scene.K, pose=scene.pose, instance_mask=scene.mask)
    assert len(grasps) == 2
    assert all(np.isfinite([g.u, g.v, g.theta, g.opening, g.jaw, g.depth, g.quality]).all() for g in grasps)
    assert all(np.isfinite(g.pose).all() for g in grasps)


def test_from_bundle_loads_the_same_cascade_and_refuses_a_peer(tiny, scene):
    options = CascadeOptions(detector="oracle")
    loaded = Cascade.from_bundle(tiny.bundle, options=options)
    assert loaded.options == options and loaded.detector is None and str(loaded.device) == "cpu"
    direct = Cascade(Bundle(tiny.bundle), "cpu", options)
    a = loaded(scene.rgb, scene.depth, instance_mask=scene.mask)
    b = direct(scene.rgb, scene.depth, instance_mask=scene.mask)
    assert [g.params.tolist() for g in a] == [g.params.tolist() for g in b]
    assert Cascade.from_bundle(tiny.bundle).options == CascadeOptions()
    with pytest.raises(GraspDataError, match="no detector network"):
        Cascade.from_bundle(tiny.peer)


def test_the_detector_skips_the_masks_of_detections_below_the_score_threshold(tiny):
    """Mask R-CNN's own threshold is raised to the cascade's, so no mask is made for a detection it drops."""
    assert _cascade(tiny, score_threshold=0.7).detector.roi_heads.score_thresh == 0.7
    assert _cascade(tiny, score_threshold=0.0).detector.roi_heads.score_thresh == 0.05  # torchvision's own


def _outputs(net, x: torch.Tensor) -> list[torch.Tensor]:
    with torch.no_grad():
        out = net(x)
    return list(out) if isinstance(out, tuple | list) else [out]


def test_channels_last_inference_gives_the_same_outputs(tiny):
    """Y-Net, Q-Net and the peer run channels-last at inference (faster on CPU): the same numbers as before (the
    detector: the test below)."""
    for path, name, shape in ((tiny.bundle, "ynet", (5, 3, 32, 32)), (tiny.bundle, "qnet", (2, 1, 32, 32)),
                              (tiny.peer, "grconvnet", (1, 4, 64, 64))):  # fmt: skip
        bundle = Bundle(path)
        plain, fast = bundle.model(name), bundle.model(name, channels_last=True)
        assert next(fast.parameters()).is_contiguous(memory_format=torch.channels_last)
        x = torch.randn(shape, generator=torch.Generator().manual_seed(0))
        for p, q in zip(_outputs(plain, x), _outputs(fast, x), strict=True):
            assert torch.allclose(p, q, atol=1e-5)


def test_the_cascade_runs_its_detector_channels_last_with_the_same_detections(tiny):
    """The detector at inference as the cascade runs it (channels-last) finds what the default layout finds."""
    fast = _cascade(tiny).detector
    conv = next(m for m in fast.modules() if isinstance(m, torch.nn.Conv2d))
    assert conv.weight.is_contiguous(memory_format=torch.channels_last)
    plain = Bundle(tiny.bundle).model("detector")
    for net in (fast, plain):
        net.roi_heads.score_thresh = 0.0  # the 2-step detector's scores are low: keep every detection
    x = [torch.rand((4, *SIZE), generator=torch.Generator().manual_seed(0))]
    with torch.no_grad():
        a, b = fast(x)[0], plain(x)[0]
    top = min(5, len(a["scores"]))
    assert top > 0 and len(b["scores"]) >= top
    assert torch.allclose(a["scores"][:top], b["scores"][:top], atol=1e-4)
    assert torch.allclose(a["boxes"][:top], b["boxes"][:top], atol=1e-2)
    assert torch.allclose(a["masks"][:top], b["masks"][:top], atol=1e-3)


def test_the_detector_keeps_the_cascades_number_of_region_proposals_and_zero_keeps_the_bundles(
    tiny, tmp_path
):
    """`proposals` sets the RPN's proposals per level before NMS and in all after it; fewer proposals give fewer
    detections (each detection is a proposal's refined box). 0 keeps what the bundle was trained with."""
    configured = Bundle(tiny.bundle).config("detector")
    counts = {}
    for n in (1, 3, PROPOSALS):
        net = _cascade(tiny, proposals=n).detector
        assert net.rpn._pre_nms_top_n["testing"] == net.rpn._post_nms_top_n["testing"] == n
        assert net.rpn._post_nms_top_n["training"] == configured.rpn_post_nms_top_n_train
        # keep every box of every proposal: the untrained head's scores can underflow to 0, so "> -1", not "> 0"
        net.roi_heads.score_thresh, net.roi_heads.nms_thresh = -1.0, 1.0
        with torch.no_grad():
            x = [torch.rand((4, *SIZE), generator=torch.Generator().manual_seed(0))]
            counts[n] = len(net(x)[0]["boxes"])
    assert counts[1] <= 1 < counts[3] <= 3 < counts[PROPOSALS]
    own = shutil.copytree(tiny.bundle, tmp_path / "own")  # a bundle trained with 7 and 5 of its own
    index = json.loads((own / "bundle.json").read_text())
    index["networks"]["detector"]["config"].update(rpn_pre_nms_top_n_test=7, rpn_post_nms_top_n_test=5)
    (own / "bundle.json").write_text(json.dumps(index))
    default = Cascade(Bundle(own), "cpu", CascadeOptions())
    for rpn, budget in ((default.detector.rpn, (7, 5)), (default.second().rpn, (PROPOSALS, PROPOSALS))):
        assert (rpn._pre_nms_top_n["testing"], rpn._post_nms_top_n["testing"]) == budget
    weights = Bundle(tiny.bundle).model("detector").state_dict()
    assert all(
        torch.equal(weights[k], v) for k, v in _cascade(tiny, proposals=1).detector.state_dict().items()
    )


def test_where_the_first_look_keeps_no_object_the_detector_looks_again_with_more_proposals(tiny, scene):
    """The second look runs the same weights with `second_look` proposals, only where the first keeps no object
    (none above the threshold, large enough, standing on the support); the fallback then ranks both looks."""
    blob, small = (scene.mask == 1, 0.9), (np.zeros_like(scene.mask, bool), 0.95)
    small[0][0, 0] = True  # one pixel: above the threshold, too small to be an object
    cascade = _cascade(tiny, support_ring=0.0, fallback_score=0.1)
    looks: list[str] = []

    def objects(first, again) -> list[float]:
        cascade._detect = lambda rgb, filled: looks.append("first") or first
        cascade._look_again = lambda rgb, filled: looks.append("again") or again
        looks.clear()
        return [o.score for o in cascade.objects(scene.rgb, scene.depth, None)]

    assert (
        objects([blob], [(scene.mask == 2, 0.8)]) == [0.9] and looks == ["first"] and not cascade.looked_again
    )
    assert objects([small], [blob]) == [0.9] and looks == ["first", "again"] and cascade.looked_again
    assert objects([(scene.mask == 1, 0.3)], [(scene.mask == 2, 0.2)]) == [0.3]  # the likeliest of both looks
    assert objects([blob], []) == [0.9] and not cascade.looked_again  # reset by the next image
    once = _cascade(tiny, second_look=0)
    once._detect = lambda rgb, filled: looks.append("first") or [(scene.mask == 1, 0.3)]
    looks.clear()
    assert once.objects(scene.rgb, scene.depth, None) == [] and looks == ["first"] and not once.looked_again


def test_the_second_look_is_the_same_detector_with_more_proposals_and_only_where_it_would_see_more(
    tiny, tmp_path
):
    cascade = _cascade(tiny, score_threshold=0.7)
    second = cascade.second()
    assert second is cascade.second() and cascade.looks_again
    assert second.rpn._pre_nms_top_n["testing"] == second.rpn._post_nms_top_n["testing"] == PROPOSALS
    assert second.roi_heads.score_thresh == cascade.detector.roi_heads.score_thresh == 0.7
    weights = cascade.detector.state_dict()
    assert all(torch.equal(weights[k], v) for k, v in second.state_dict().items())
    big = shutil.copytree(tiny.bundle, tmp_path / "big")  # a bundle that keeps torchvision's 1000 itself
    index = json.loads((big / "bundle.json").read_text())
    index["networks"]["detector"]["config"].update(rpn_pre_nms_top_n_test=1000, rpn_post_nms_top_n_test=1000)
    (big / "bundle.json").write_text(json.dumps(index))
    assert not Cascade(Bundle(big), "cpu", CascadeOptions()).looks_again
    assert Cascade(Bundle(big), "cpu", CascadeOptions(proposals=100)).looks_again
    assert not _cascade(tiny, second_look=0).looks_again and not _cascade(tiny, detector="oracle").looks_again


def test_negative_proposals_and_keys_that_training_reads_are_refused(tiny):
    with pytest.raises(ValueError, match="proposals must be >= 0"):
        CascadeOptions(proposals=-1)
    with pytest.raises(ValueError, match="proposals must be >= 0"):
        CascadeOptions(second_look=-1)
    with pytest.raises(ValueError, match="lr"):  # a training key would make the network another one
        Bundle(tiny.bundle).model("detector", inference={"lr": 1.0, "rpn_post_nms_top_n_test": 3})


def test_the_first_look_keeps_the_option_or_the_bundles_own_before_and_after_nms():
    own = SimpleNamespace(rpn_pre_nms_top_n_test=7, rpn_post_nms_top_n_test=5)
    assert first_look(own, 0) == [7, 5] and first_look(own, 3) == [3, 3]


def test_a_height_only_detector_is_given_the_height_channel_alone(tiny, scene, tmp_path):
    run, bundle = tmp_path / "detector", tmp_path / "bundle"
    short = ["steps=2", "workers=0", "log_every=1", "val_every=2", "checkpoint_every=2", "val_limit=4"]
    argv = ["detector", "--preset", "demo-cpu", "--data", str(tiny.data), "--out", str(run), "--set", *short,
            *NETS["detector"], "input=height"]  # fmt: skip
    assert train_main(argv) == 0
    assert train_main(["bundle", f"--detector={run}", *(f"--{n}={tiny.runs[n]}" for n in ("ynet", "qnet")),
                       "-o", str(bundle)]) == 0  # fmt: skip
    cascade, seen = Cascade(Bundle(bundle), "cpu", CascadeOptions(score_threshold=0.0)), []
    cascade.detector.register_forward_hook(lambda _m, inputs, _o: seen.extend(x.clone() for x in inputs[0]))
    cascade(scene.rgb, scene.depth)
    assert len(seen) == 1 and seen[0].shape == (1, *SIZE)
    assert torch.allclose(seen[0][0], height_tensor(cascade.height, HEIGHT_SCALE).clamp(*HEIGHT_CLAMP)[0])
