"""height_parallax_px: the image distance, in a second view, of a point above the ground from the ground
point the first view sees on the same ray."""
import numpy as np

from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.registration.geometry import height_parallax_px


def _view(eye, target=(0.0, 8.0, 0.0)):
    R, t = look_at(np.asarray(eye, float), np.asarray(target, float))
    return R, t


def test_height_parallax_matches_projection_of_the_lifted_point():
    K = intrinsics(500.0, 640, 480)
    Ra, ta = _view([0.0, 0.0, 2.0])
    Rb, tb = _view([0.5, 0.0, 2.0])
    Ha, Hb = ground_homography(K, Ra, ta), ground_homography(K, Rb, tb)
    xy = np.array([[0.0, 8.0], [1.0, 5.0], [-2.0, 20.0]])
    h = 0.3
    d = height_parallax_px(Ha, Hb, K, xy, h)
    # the lifted point, by hand: on the ray from view a's centre through X, at height h
    Ca = -Ra.T @ ta
    X = np.concatenate([xy, np.zeros((3, 1))], 1)
    P = Ca + (1 - h / Ca[2]) * (X - Ca)
    c = P @ Rb.T + tb
    uv = (c @ K.T)[:, :2] / c[:, 2:3]
    np.testing.assert_allclose(d, np.linalg.norm(uv - apply_homography(Hb, xy), axis=1), rtol=1e-9)
    # same image in view a; larger parallax for near points; none without a baseline
    ca = P @ Ra.T + ta
    np.testing.assert_allclose((ca @ K.T)[:, :2] / ca[:, 2:3], apply_homography(Ha, xy), atol=1e-9)
    assert d[1] > d[0] > d[2] > 0
    np.testing.assert_allclose(height_parallax_px(Ha, 3.0 * Ha, K, xy, h), 0.0, atol=1e-9)


def test_height_parallax_grows_with_the_baseline():
    K = intrinsics(500.0, 640, 480)
    Ha = ground_homography(K, *_view([0.0, 0.0, 2.0]))
    d = [height_parallax_px(Ha, ground_homography(K, *_view([b, 0.0, 2.0])), K, np.array([[0.0, 10.0]]), 0.1)[0]
         for b in (0.1, 0.2, 0.4)]
    assert d[0] < d[1] < d[2]
    np.testing.assert_allclose(d[1] / d[0], 2.0, rtol=0.05)
