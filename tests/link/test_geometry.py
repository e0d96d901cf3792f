"""Camera recovery from ground homographies, horizons, interpolation, view angle -> world heading."""
import numpy as np
import pytest

from keypose_flow.camera import Camera, apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.linking import ground_positions, world_headings, wrap_angle
from keypose_flow.registration import (below_horizon_px, camera_center_from_ground_homography,
                                       camera_from_ground_homography, interpolate_homographies)

K = intrinsics(600.0, 640, 480)


def _cam(eye, target):
    R, t = look_at(np.asarray(eye, float), np.asarray(target, float))
    return R, t


def test_static_camera_centre_any_scale_and_sign():
    R, t = _cam((1.0, -8.0, 2.5), (0.0, 0.0, 0.8))
    H = ground_homography(K, R, t)
    for s in (1.0, 0.01, -3.0):
        R2, t2, C, _ = camera_from_ground_homography(s * H, K)
        np.testing.assert_allclose(C, [1.0, -8.0, 2.5], atol=1e-9)
        np.testing.assert_allclose(R2, R, atol=1e-9)


def test_moving_camera_centres_batched():
    eyes = np.stack([np.linspace(-3, 12, 40), np.linspace(-9, -5, 40), 1.5 + 0.2 * np.sin(np.arange(40))], 1)
    targets = np.stack([np.linspace(0, 16, 40), np.zeros(40), np.full(40, 0.9)], 1)
    Hs = []
    for e, g in zip(eyes, targets):
        R, t = _cam(e, g)
        H = ground_homography(K, R, t)
        Hs.append(H / H[2, 2])
    C = camera_center_from_ground_homography(np.array(Hs), K)
    np.testing.assert_allclose(C, eyes, atol=1e-8)


def test_horizon_sign_visible_ground_positive():
    R, t = _cam((0.0, -6.0, 2.0), (0.0, 0.0, 0.0))
    cam = Camera(K, R, t, 640, 480)
    H = cam.ground_homography()
    uv, _ = cam.project(np.array([[0.0, 0.0, 0.0], [0.0, 30.0, 0.0]]))
    d = below_horizon_px(-2.0 * H, K, uv)
    assert np.all(d > 0)
    # a point above the horizon (sky) is negative
    assert below_horizon_px(H, K, np.array([[320.0, 0.0]]))[0] < 0


def test_interpolate_homographies_bridges_invalid_frames():
    Hs = np.array([np.eye(3) + np.array([[0, 0, x], [0, 0, 0], [0, 0, 0]]) for x in np.arange(6.0)])
    valid = np.array([1, 0, 0, 1, 1, 0], bool)
    out = interpolate_homographies(Hs * np.array([1, 5, 5, -2, 3, 1.0])[:, None, None], valid)
    np.testing.assert_allclose(out[:, 0, 2], [0, 1, 2, 3, 4, 4], atol=1e-9)


def test_heading_from_view_angle_moving_camera():
    rng = np.random.default_rng(3)
    T = 30
    Hs, Cs = [], []
    for i in range(T):
        eye = np.array([0.5 * i - 2, -7.0 + 0.1 * i, 2.0])
        R, t = _cam(eye, (0.5 * i, 0.0, 0.8))
        H = ground_homography(K, R, t)
        Hs.append(H / H[2, 2]); Cs.append(eye)
    Hs, Cs = np.array(Hs), np.array(Cs)
    f = rng.integers(0, T, 50)
    xy = np.stack([0.5 * f + rng.normal(0, 0.5, 50), rng.normal(0, 1, 50)], 1)
    heading = rng.uniform(-np.pi, np.pi, 50)
    az = np.arctan2(xy[:, 1] - Cs[f, 1], xy[:, 0] - Cs[f, 0])
    phi = wrap_angle(heading - az)
    uv = apply_homography(Hs[f], xy[:, None])[:, 0]
    g = ground_positions(f, uv, Hs)
    np.testing.assert_allclose(g, xy, atol=1e-8)
    h = world_headings(f, g, phi, Hs, K)
    np.testing.assert_allclose(wrap_angle(h - heading), 0, atol=1e-8)


def test_bad_shapes_raise_with_place():
    with pytest.raises(ValueError, match="camera_from_ground_homography"):
        camera_from_ground_homography(np.eye(2), K)
