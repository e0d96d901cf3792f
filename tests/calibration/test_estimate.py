"""Automatic camera calibration from a person's boxes (keypose_flow.calibration), on synthetic scenes
with known cameras: static, panning, following and hand-held cameras, several seeds, paths and
camera heights.

Targets (issue 16): focal length within 10 %, horizon row within 5 px, camera height within 10 %.
A static camera's focal length is not determined by boxes (it trades off against the distance): the
estimator must say so, and with an assumed focal length still get horizon and height right.
"""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.calibration import (camera_from_horizon, estimate_camera, horizon_row,
                                      horizon_row_of_homography, level_camera)
from keypose_flow.camera import apply_homography

from .calib_scenes import SCENES, pair_homographies, scene, truth


def _estimate(sc: dict, **kw):
    W, H = sc["width"], sc["height"]
    Hp = None if sc["static"] else pair_homographies(sc, noise_px=0.2, seed=1)
    kw.setdefault("assume_focal_px", float(max(W, H)))
    return estimate_camera(sc["person_box"].astype(float), W, H, static=sc["static"], H_pair=Hp, **kw)


def _errors(sc: dict, est) -> tuple[float, float, float]:
    tr = truth(sc, est.ref_frame)
    return (abs(est.f_px / tr["f"] - 1), abs(est.horizon_v - tr["horizon_v"]),
            abs(est.camera_height_m / tr["camera_height"] - 1))


@pytest.mark.slow
def test_table_over_scenes():
    """Every scene meets the targets; the focal length is estimated on every moving camera and
    reported as assumed (not observed) on every static one."""
    rows = []
    for spec in SCENES:
        sc = scene(*spec)
        est = _estimate(sc)
        assert est.success, (spec, est.message)
        ef, eh, ez = _errors(sc, est)
        rows.append((spec, ef, eh, ez, est.assumed))
        if sc["static"]:
            assert est.assumed == ("focal_px",), (spec, est.message)
            assert "ASSUMED focal_px" in est.message
        else:
            assert est.assumed == (), (spec, est.message)
            assert ef < 0.10, (spec, est.message)
        assert eh < 5.0, (spec, est.message)
        assert ez < 0.10, (spec, est.message)
    moving = [r for r in rows if not scene(*r[0])["static"]]
    assert np.median([r[1] for r in moving]) < 0.05
    assert np.median([r[2] for r in rows]) < 3.0


@pytest.mark.slow  # two 120-frame scenes
def test_a_turning_camera_keeps_its_horizon_level():
    """With the exact chain of a tripod pan (turning only: pan and tilt), every frame's roll is zero:
    the horizon within 2 px (it missed by 5.6 and 7.0 px before that constraint). A camera that glides
    over the ground (follow) is not taken for a turning one."""
    for spec in (("pan", 2, "s_curve", 2.0), ("pan", 8, "circle", 3.0), ("follow", 3, "circle", 2.0)):
        sc = scene(*spec)
        Hp = pair_homographies(sc, noise_px=0.0, seed=1)
        est = estimate_camera(sc["person_box"].astype(float), sc["width"], sc["height"], static=False, H_pair=Hp)
        assert est.success, est.message
        ef, eh, ez = _errors(sc, est)
        assert eh < 2.0 and ef < 0.02 and ez < 0.03, (spec, ef, eh, ez)
        assert ("only turns" in est.message) == (spec[0] == "pan"), est.message


def test_static_focal_is_reported_missing():
    sc = scene(*SCENES[0])
    est = _estimate(sc, assume_focal_px=None)
    assert not est.success
    assert est.unobserved == ("focal_px",)
    assert "focal_px" in est.message and "camera.yaml" in est.message
    assert np.isnan(est.H_ground_ref).all()       # no silent guess


def test_static_with_given_focal():
    sc = scene(*SCENES[0])
    tr = truth(sc, 0)
    est = _estimate(sc, partial={"focal_px": tr["f"]})
    assert est.success and est.given == ("focal_px",) and est.assumed == ()
    assert est.f_px == tr["f"]
    assert abs(est.horizon_v - tr["horizon_v"]) < 3.0
    assert abs(est.camera_height_m / tr["camera_height"] - 1) < 0.05


def test_camera_height_scales_with_stature():
    sc = scene(*SCENES[4])
    a = _estimate(sc, stature_m=1.70)
    b = _estimate(sc, stature_m=1.87)
    assert a.success and b.success
    assert b.camera_height_m / a.camera_height_m == pytest.approx(1.1, rel=0.02)
    assert b.f_px == pytest.approx(a.f_px, rel=0.02)


def test_ground_homography_is_metric():
    """The estimated ground frame measures the walk like the true one (distances within 10 %)."""
    sc = scene(*SCENES[2])
    est = _estimate(sc)
    assert est.success
    from keypose_flow.calibration import box_points
    _, foot = box_points(sc["person_box"].astype(float))
    ref = est.ref_frame
    i, j = 10, len(foot) - 10
    true_pts = [apply_homography(np.linalg.inv(sc["H_ground"][k]), foot[k][None])[0] for k in (i, j)]
    est_pts = [apply_homography(np.linalg.inv(est.H_ground[k]), foot[k][None])[0] for k in (i, j)]
    d_true = np.linalg.norm(true_pts[1] - true_pts[0])
    d_est = np.linalg.norm(est_pts[1] - est_pts[0])
    assert d_est == pytest.approx(d_true, rel=0.10)
    # the estimate's convention: camera centre above the ground origin, Y ahead
    C = -est.R.T @ est.t
    assert np.allclose(C[:2], 0.0, atol=1e-9) and C[2] == pytest.approx(est.camera_height_m)
    assert np.allclose(est.H_ground[ref], est.H_ground_ref / est.H_ground_ref[2, 2])


def test_outlier_boxes_and_missing_frames():
    sc = scene(*SCENES[4])
    boxes = sc["person_box"].astype(float).copy()
    rng = np.random.default_rng(3)
    T = len(boxes)
    bad = rng.choice(T, T // 7, replace=False)
    W, H = sc["width"], sc["height"]
    for i in bad:             # boxes on something else: random place and size
        u0, v0 = rng.uniform(0, W - 60), rng.uniform(0, H - 80)
        boxes[i] = (u0, v0, u0 + rng.uniform(10, 50), v0 + rng.uniform(30, 80))
    missing = rng.choice(np.setdiff1d(np.arange(T), bad), T // 5, replace=False)
    boxes[missing] = np.nan
    Hp = pair_homographies(sc, noise_px=0.2, seed=1)
    est = estimate_camera(boxes, W, H, static=False, H_pair=Hp)
    assert est.success, est.message
    ef, eh, ez = _errors(sc, est)
    assert ef < 0.10 and eh < 5.0 and ez < 0.10
    assert est.n_valid == T - len(missing)
    assert not est.inliers[missing].any()
    assert (~est.inliers[bad]).mean() >= 0.8


def test_standing_person_is_degenerate():
    """A golfer at one spot: no depth change, so neither focal length nor horizon; with both given,
    the camera height follows from the person's height in the image."""
    sc = scene("static", 5, "straight", 2.0, activity="golf", n_frames=60)
    W, H = sc["width"], sc["height"]
    boxes = sc["person_box"].astype(float)
    est = estimate_camera(boxes, W, H)
    assert not est.success
    assert "horizon_v" in est.unobserved
    assert "camera.yaml" in est.message
    est = estimate_camera(boxes, W, H, assume_focal_px=float(max(W, H)))
    assert not est.success            # the assumption does not rescue a missing horizon
    tr = truth(sc, 0)
    est = estimate_camera(boxes, W, H, partial={"focal_px": tr["f"], "horizon_v": tr["horizon_v"]},
                          stature_m=tr["stature"])
    assert est.success, est.message
    assert est.camera_height_m == pytest.approx(tr["camera_height"], rel=0.10)


def test_too_few_frames():
    sc = scene(*SCENES[0])
    boxes = sc["person_box"].astype(float).copy()
    boxes[5:] = np.nan
    est = estimate_camera(boxes, sc["width"], sc["height"])
    assert not est.success and "too few frames" in est.message
    assert set(est.unobserved) == {"focal_px", "horizon_v", "camera_height_m"}


def test_deterministic():
    sc = scene(*SCENES[2])
    a, b = _estimate(sc), _estimate(sc)
    assert a.f_px == b.f_px and a.horizon_v == b.horizon_v and np.array_equal(a.H_ground_ref, b.H_ground_ref)


def test_misuse_raises():
    boxes = np.zeros((20, 4))
    with pytest.raises(ValueError, match="boxes must be"):
        estimate_camera(np.zeros((20, 3)), 320, 240)
    with pytest.raises(ValueError, match="unknown partial"):
        estimate_camera(boxes, 320, 240, partial={"focal": 300})
    with pytest.raises(ValueError, match="needs H_pair"):
        estimate_camera(boxes, 320, 240, static=False)
    with pytest.raises(ValueError, match="H_pair must be"):
        estimate_camera(boxes, 320, 240, static=False, H_pair=np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="stature_m"):
        estimate_camera(boxes, 320, 240, stature_m=0)


def test_geometry_round_trip():
    W, H = 640, 480
    for f, pitch, roll in ((500.0, 0.2, 0.0), (800.0, -0.05, 0.03), (300.0, 0.6, -0.1)):
        K, R, t, Hg = level_camera(f, pitch, roll, 1.8, W, H)
        assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
        hv = horizon_row(f, pitch, roll, H)
        assert horizon_row_of_homography(Hg, W) == pytest.approx(hv, abs=1e-6)
        # a far ground point straight ahead images on the horizon at the centre column
        far = apply_homography(Hg, np.array([[0.0, 1e7]]))[0]
        if roll == 0:
            assert far[1] == pytest.approx(hv, abs=1e-3)
        K2, R2, t2, H2 = camera_from_horizon(f, hv, 1.8, W, H, roll=roll)
        assert np.allclose(H2, Hg) and np.allclose(R2, R)
    with pytest.raises(ValueError):
        camera_from_horizon(-1.0, 100.0, 1.5, W, H)


def _walk_axes(f: float, W: int = 320, Hh: int = 240, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Boxes and principal axes (0.5 px noise) of a 1.7 m person walking across and away from a static
    level camera 2.5 m up, pitched 25 deg down, focal ``f`` px."""
    from keypose_flow.calibration.geometry import level_camera
    K, R, t, _ = level_camera(f, np.radians(25.0), 0.0, 2.5, W, Hh)
    s = np.linspace(0, 1, 100)
    boxes, axes = [], []
    for x, y in zip(-1.5 + 3.0 * s, 3.0 + 3.0 * s):
        ft = K @ (R @ np.array([x, y, 0.0]) + t)
        hd = K @ (R @ np.array([x, y, 1.7]) + t)
        ft, hd = ft[:2] / ft[2], hd[:2] / hd[2]
        w, uc = 0.15 * (ft[1] - hd[1]), 0.5 * (ft[0] + hd[0])
        boxes.append([uc - w + 0.5, hd[1] + 0.5, uc + w + 0.5, ft[1] + 0.5])
        axes.append([*hd, *ft])
    axes = np.array(axes) + np.random.default_rng(seed).normal(0.0, 0.5, (100, 4))
    return np.array(boxes), axes


def test_an_ultra_wide_focal_length_is_not_estimated_from_the_person():
    """A fitted field of view over 90 deg across the longer side (f < 0.5 max(W, H)) is reported as not
    determined, even at +- 1 px: the gait's box changes fit a wide lens's perspective (stress w25: f =
    122 +- 2 px at 320 px, true 654). Given, such a focal length is used; a normal one is estimated."""
    from keypose_flow.calibration.estimate import MIN_FOCAL
    assert MIN_FOCAL == 0.5
    boxes, axes = _walk_axes(128.0)
    e = estimate_camera(boxes, 320, 240, stature_m=1.7, static=True, axes=axes)
    assert not e.success and "focal_px" in e.unobserved and "f = 127" in e.message
    e = estimate_camera(boxes, 320, 240, stature_m=1.7, static=True, axes=axes, partial={"focal_px": 128.0})
    assert e.success and abs(e.horizon_v - (119.5 - 128.0 * np.tan(np.radians(25.0)))) < 2.0
    boxes, axes = _walk_axes(320.0)
    e = estimate_camera(boxes, 320, 240, stature_m=1.7, static=True, axes=axes)
    assert e.success and abs(e.f_px - 320.0) < 5.0
