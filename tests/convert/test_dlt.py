import numpy as np
import pytest

from graspdata.convert.dlt import decompose, fit_camera, rq
from tests.fake_cornell import CAMERA, Camera


def views(camera: Camera, step: int = 8, seed: int = 0):
    """World points (m) on a bumpy table seen at the integer pixels of a 480x640 image, and their z."""
    v, u = (a.ravel().astype(float) for a in np.mgrid[0:480:step, 0:640:step])
    height = np.random.default_rng(seed).uniform(0, 80, u.size)
    points, z = camera.points(u, v, height)
    return points / 1000, np.column_stack([u, v]), z / 1000


def test_recovers_intrinsics_pose_and_depth_of_a_known_camera():
    points, pixels, z = views(CAMERA)
    fit = fit_camera(points, pixels)
    assert fit.rms < 1e-6
    assert np.allclose(fit.K, CAMERA.K, atol=1e-6)
    assert np.allclose(fit.pose, CAMERA.pose, atol=1e-8)
    assert np.allclose(fit.depth(points), z, atol=1e-9)
    assert np.allclose(fit.project(points), pixels, atol=1e-6)


def test_other_camera_with_skewless_off_centre_principal_point():
    cam = Camera.looking_at(centre=(300.0, -400.0, 1500.0), target=(700.0, 50.0, 0.0))
    cam = Camera(np.array([[900.0, 0, 300.0], [0, 880.0, 250.0], [0, 0, 1]]), cam.R, cam.centre)
    points, pixels, _ = views(cam, step=16)
    fit = fit_camera(points, pixels)
    assert np.allclose(fit.K, cam.K, atol=1e-5)
    assert np.linalg.det(fit.R) == pytest.approx(1.0)


def test_pixel_noise_shows_in_the_rms_error():
    points, pixels, _ = views(CAMERA, step=4)
    noisy = pixels + np.random.default_rng(1).normal(0, 3.0, pixels.shape)
    assert 3.5 < fit_camera(points, noisy).rms < 4.8  # 2-D error of sigma 3 px per axis: ~4.24


def test_scrambled_correspondences_give_a_poor_fit():
    points, pixels, _ = views(CAMERA)
    shuffled = pixels[np.random.default_rng(2).permutation(len(pixels))]
    assert fit_camera(points, shuffled).rms > 50


def test_too_few_points_cannot_be_fitted():
    assert fit_camera(np.zeros((5, 3)), np.zeros((5, 2))).rms == np.inf


def test_rq_and_decompose_are_exact():
    m = np.random.default_rng(3).normal(size=(3, 3))
    u, q = rq(m)
    assert np.allclose(u @ q, m)
    assert np.allclose(np.tril(u, -1), 0) and (np.diag(u) > 0).all()
    assert np.allclose(q @ q.T, np.eye(3))
    k, r, centre = decompose(
        -3.0 * np.hstack([CAMERA.K @ CAMERA.R, -CAMERA.K @ CAMERA.R @ CAMERA.centre[:, None]])
    )
    assert np.allclose(k, CAMERA.K) and np.allclose(r, CAMERA.R) and np.allclose(centre, CAMERA.centre)
