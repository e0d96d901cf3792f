"""The gait prior of the automatic camera (keypose_flow.calibration.gait; EstimateConfig.gait_period).

A person of stature 1.70 m walks towards a static camera with a long lens (f = 2.5 x max(W, H)): her
boxes leave the focal length open (it only scales her depth), so without the gait it is assumed
(max(W, H), 60 % short); her steps, 0.494 x stature every 15 frames, fix it. Also the cadence read from a
synthetic walker's legs, the step length on a known ground, and the assumed/given labels of
``estimate_camera``'s message (built once, no rewriting).
"""
import numpy as np
import pytest

from keypose_flow.calibration import estimate_camera
from keypose_flow.calibration.auto import auto_camera
from keypose_flow.calibration.estimate import EstimateConfig
from keypose_flow.calibration.gait import GaitMeasure, step_length, step_period
from keypose_flow.calibration.geometry import horizon_row, level_camera

W, H = 320, 240
S = 1.70


def _walk(f=800.0, T=100, period=15.0, toward=True, seed=0, k=0.494):
    """Boxes (T, 4) of a segment of stature S walking at k S per ``period`` frames, and the true camera."""
    K, R, t, Hg = level_camera(f, np.radians(6.0), 0.0, 2.0, W, H)
    rng = np.random.default_rng(seed)
    s = k * S / period * np.arange(T)
    X = np.c_[0.3 + 0.0 * s, 16.0 - s] if toward else np.c_[-2.0 + s, 9.0 + 0.0 * s]
    foot = np.c_[X, np.zeros(T)]
    head = foot + [0.0, 0.0, S]
    C = lambda P: (P @ R.T + t) @ K.T  # noqa: E731
    uf, uh = C(foot), C(head)
    uf, uh = uf[:, :2] / uf[:, 2:], uh[:, :2] / uh[:, 2:]
    h = uf[:, 1] - uh[:, 1]
    uc = uf[:, 0] + rng.normal(0, 0.3, T)
    boxes = np.c_[uc - 0.2 * h + 0.5, uh[:, 1] + 0.5 + rng.normal(0, 0.3, T), uc + 0.2 * h + 0.5,
                  uf[:, 1] + 0.5 + rng.normal(0, 0.3, T)]
    return boxes, Hg


def test_step_length_on_the_true_ground():
    boxes, Hg = _walk()
    assert step_length(Hg, boxes, 15.0) == pytest.approx(0.494 * S, rel=0.03)
    # across the view too, and NaN for a clip shorter than two strides
    boxes, Hg = _walk(toward=False)
    assert step_length(Hg, boxes, 15.0) == pytest.approx(0.494 * S, rel=0.03)
    assert np.isnan(step_length(Hg, boxes[:50], 15.0))


def test_the_gait_fixes_a_long_lens_on_a_walk_towards_the_camera():
    boxes, _ = _walk(f=800.0)
    plain = auto_camera(boxes, W, H, stature_m=S, static=True)
    assert plain.estimate.success and "focal_px" in plain.estimate.assumed
    assert plain.estimate.f_px == pytest.approx(320.0)
    g = GaitMeasure(15.0, 0.3, 100, True, "synthetic")
    res = auto_camera(boxes, W, H, stature_m=S, static=True, gait=g)
    e = res.estimate
    assert e.success and e.f_px == pytest.approx(800.0, rel=0.15)
    assert e.gait["focal_from_gait"] and "focal_px" not in e.assumed
    assert "camera_from_gait" in [w[0] for w in res.warnings]
    # steps assumed 25 % too short put the focal length about that much short: the prior's own error
    short = EstimateConfig(gait_period=15.0, gait_step_per_stature=0.494 * 0.75)
    e2 = estimate_camera(boxes, W, H, stature_m=S, static=True, config=short, assume_focal_px=320.0)
    assert e2.success and 0.6 * 800 < e2.f_px < 0.9 * 800
    # an unsuccessful cadence is no gait prior
    off = auto_camera(boxes, W, H, stature_m=S, static=True, gait=GaitMeasure(np.nan, 0.0, 100, False, "none"))
    assert off.estimate.f_px == pytest.approx(320.0) and not off.estimate.gait


def test_the_gait_leaves_a_determined_camera_alone():
    boxes, _ = _walk(f=320.0, toward=False)
    a = estimate_camera(boxes, W, H, stature_m=S, static=True, assume_focal_px=320.0)
    b = estimate_camera(boxes, W, H, stature_m=S, static=True, assume_focal_px=320.0,
                        config=EstimateConfig(gait_period=15.0))
    assert b.horizon_v == pytest.approx(a.horizon_v, abs=1.0)
    assert b.camera_height_m == pytest.approx(a.camera_height_m, rel=0.03)


def _legs(T=100, stride=30.0, seed=0):
    """A textured background and two legs swinging with the stride period: frames and a fixed box."""
    rng = np.random.default_rng(seed)
    bg = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    frames = np.repeat(bg[None], T, axis=0)
    import cv2
    for t in range(T):
        a = 0.35 * np.sin(2 * np.pi * t / stride)
        for sgn, col in ((1, (30, 30, 200)), (-1, (200, 40, 40))):
            x0, y0 = 160, 120
            x1, y1 = int(x0 + sgn * 80 * np.sin(a)), int(y0 + 80 * np.cos(a))
            cv2.line(frames[t], (x0, y0), (x1, y1), col, 8)
    boxes = np.tile([120.0, 40.0, 200.0, 205.0], (T, 1))
    return frames, boxes


def test_step_period_of_swinging_legs():
    frames, boxes = _legs(stride=30.0)
    g = step_period(frames, boxes, 25.0)
    assert g.success and g.period == pytest.approx(15.0, rel=0.05)
    assert "steps a minute" in g.message
    # a still image has no gait
    still = np.repeat(frames[:1], 100, axis=0)
    assert not step_period(still, boxes, 25.0).success
    with pytest.raises(ValueError, match="boxes must be"):
        step_period(frames, boxes[:10], 25.0)


def test_assumed_keys_are_labelled_once():
    boxes, _ = _walk(f=800.0)
    hv = horizon_row(800.0, np.radians(6.0), 0.0, H)
    e = estimate_camera(boxes, W, H, stature_m=S, static=True, partial={"focal_px": 800.0, "horizon_v": hv},
                        assumed_keys=("focal_px",))
    assert e.success and e.given == ("horizon_v",) and e.assumed == ("focal_px",)
    assert "estimated from the person (assumed: focal_px; given: horizon_v)" in e.message
    assert e.camera_height_m == pytest.approx(2.0, rel=0.03)
    with pytest.raises(ValueError, match="assumed_keys"):
        estimate_camera(boxes, W, H, stature_m=S, static=True, partial={}, assumed_keys=("focal_px",))
