"""keypose_flow.calibration.auto.auto_camera: the fallbacks of a clip without camera.yaml, in order
(strict fit, loose fit, a static camera's silhouette axes before her boxes, a camera at eye height),
on synthetic scenes with known cameras."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.calibration import estimate_camera
from keypose_flow.calibration.auto import auto_camera

from .calib_scenes import SCENES, scene, truth
from .test_chain_silhouette import _true_axes


def _few_axes(sc: dict, frames=(0, 1, 2, 3, 4), seed: int = 0) -> np.ndarray:
    """Axes on five neighbouring frames only (the person at one depth), with 2 px of noise: they do
    not determine the horizon."""
    ax = _true_axes(sc, every=1)
    out = np.full_like(ax, np.nan)
    rng = np.random.default_rng(seed)
    out[list(frames)] = ax[list(frames)] + rng.normal(0, 2.0, (len(frames), 4))
    return out


def test_good_axes_are_used():
    sc = scene(*SCENES[0])
    W, H = sc["width"], sc["height"]
    tr = truth(sc, 0)
    res = auto_camera(sc["person_box"].astype(float), W, H, stature_m=tr["stature"], static=True,
                      axes=_true_axes(sc), partial={"focal_px": tr["f"]})
    assert res.estimate.success, res.estimate.message
    assert res.measurements == "axes"
    assert res.tier in ("strict", "loose")
    assert abs(res.estimate.horizon_v - tr["horizon_v"]) < 5.0


def test_boxes_replace_axes_that_do_not_determine_the_camera():
    """Axes of a person at one depth leave the horizon open; her boxes over the whole walk fix it,
    which beats the guess at eye height."""
    sc = scene(*SCENES[0])
    W, H = sc["width"], sc["height"]
    tr = truth(sc, 0)
    boxes = sc["person_box"].astype(float)
    axes = _few_axes(sc)
    f = {"focal_px": tr["f"]}
    alone = estimate_camera(boxes, W, H, static=True, axes=axes, stature_m=tr["stature"], partial=f)
    assert not alone.success                      # the premise: the axes alone do not do it
    res = auto_camera(boxes, W, H, stature_m=tr["stature"], static=True, axes=axes, partial=f)
    assert res.estimate.success, res.estimate.message
    assert res.measurements == "boxes"
    assert res.tier in ("strict", "loose")
    assert abs(res.estimate.horizon_v - tr["horizon_v"]) < 5.0
    text = res.estimate.message + " ".join(w[1] for w in res.warnings)
    assert "from her boxes" in text


def test_standing_person_falls_back_to_eye_height_and_says_so():
    sc = scene("static", 5, "straight", 2.0, activity="golf", n_frames=60)
    W, H = sc["width"], sc["height"]
    boxes = sc["person_box"].astype(float)
    res = auto_camera(boxes, W, H, stature_m=1.70, static=True)
    assert res.estimate.success and res.tier == "eye"
    (code, message, details), = res.warnings
    assert code == "camera_assumed" and "horizon_v" in details["assumed"]
    ok = np.isfinite(boxes).all(axis=1)
    eye = np.median(boxes[ok, 1] + 0.06 * (boxes[ok, 3] - boxes[ok, 1]))
    assert res.estimate.horizon_v == pytest.approx(eye, abs=0.5)
    # the estimate's own message names the guesses as assumed, not as given
    assert "given: " not in res.estimate.message
    assert "estimated from the person (assumed: " in res.estimate.message
    assert "horizon_v" in res.estimate.message.split("assumed: ", 1)[1].split(")", 1)[0]


def test_given_values_are_never_replaced_by_guesses():
    sc = scene("static", 5, "straight", 2.0, activity="golf", n_frames=60)
    W, H = sc["width"], sc["height"]
    tr = truth(sc, 0)
    res = auto_camera(sc["person_box"].astype(float), W, H, stature_m=tr["stature"], static=True,
                      partial={"horizon_v": tr["horizon_v"]})
    assert res.estimate.success, res.estimate.message
    assert res.estimate.horizon_v == pytest.approx(tr["horizon_v"], abs=1e-6)
    assert "horizon_v" in res.estimate.given
    assert all("horizon_v" not in w[2].get("assumed", []) for w in res.warnings)


def test_no_boxes_is_a_failure_value():
    res = auto_camera(np.full((20, 4), np.nan), 320, 240, stature_m=1.7, static=True)
    assert not res.estimate.success and res.tier == "failed" and res.warnings == []


def _prior_case(noise: float = 3.0):
    """SCENES[0] with 3 px of box noise, judged by tolerances nothing meets (so steps 1-2 fail and the
    camera-height prior of step 3 decides)."""
    from keypose_flow.calibration.estimate import EstimateConfig
    sc = scene(*SCENES[0])
    tr = truth(sc, 0)
    boxes = sc["person_box"].astype(float) + np.random.default_rng(0).normal(0.0, noise, (len(sc["person_box"]), 4))
    unreachable = EstimateConfig(max_sigma_pitch_deg=1e-4, max_rel_sigma_height=1e-5)
    return sc, tr, boxes, unreachable


def test_camera_height_prior_is_combined_with_the_clip():
    """Step 3: the posterior of the log-normal prior (median 0.94 x stature, a camera at eye height) and
    the clip — the clip's 2 m camera, not the prior's 1.6 m; a tighter prior pulls it towards 1.6 m."""
    sc, tr, boxes, cfg = _prior_case()
    W, H = sc["width"], sc["height"]
    f = {"focal_px": tr["f"]}
    res = auto_camera(boxes, W, H, stature_m=tr["stature"], static=True, partial=f, config=cfg)
    assert res.tier == "prior" and res.estimate.success, res.estimate.message
    (code, message, details), = res.warnings
    assert code == "camera_assumed" and details["assumed"] == ["camera_height_m"]
    assert "prior" in message and details["sigma"]["camera_height_m"] > 0
    e = res.estimate
    # within 2.5 of the posterior's own sigmas (3 px box noise: ~6 px, ~0.1 m)
    assert abs(e.horizon_v - tr["horizon_v"]) < 2.5 * e.sigma["horizon_v"]
    assert abs(e.camera_height_m - tr["camera_height"]) < 2.5 * e.sigma["camera_height_m"]
    h0 = 0.94 * tr["stature"]
    assert e.camera_height_m > h0 + 0.2                   # the clip moved it off the prior's median
    tighter = auto_camera(boxes, W, H, stature_m=tr["stature"], static=True, partial=f, config=cfg,
                          height_prior_sigma=0.08)
    assert tighter.tier == "prior"
    assert h0 < tighter.estimate.camera_height_m < e.camera_height_m


def test_camera_height_prior_refused_when_the_clip_disagrees():
    """A posterior more than 2.5 prior sigmas from the prior's median (here a 1.6 m x/÷ 1.05 prior
    against the clip's 2 m) is a disagreement, not an estimate: the eye-height guess, said so."""
    sc, tr, boxes, cfg = _prior_case()
    res = auto_camera(boxes, sc["width"], sc["height"], stature_m=tr["stature"], static=True,
                      partial={"focal_px": tr["f"]}, config=cfg, height_prior_sigma=0.05)
    assert res.tier == "eye"
    assert sorted(res.warnings[0][2]["assumed"]) == ["camera_height_m", "horizon_v"]


def test_a_given_camera_height_skips_the_prior():
    sc, tr, boxes, cfg = _prior_case()
    res = auto_camera(boxes, sc["width"], sc["height"], stature_m=tr["stature"], static=True,
                      partial={"focal_px": tr["f"], "camera_height_m": 2.0}, config=cfg)
    assert res.tier != "prior"
    assert res.estimate.camera_height_m == pytest.approx(2.0)
    assert all("camera_height_m" not in w[2].get("assumed", []) for w in res.warnings)


def test_a_rolled_fit_is_refused_before_the_guesses(monkeypatch):
    """A fit rolled further than 2.5 sigma of the roll prior (5 deg) is the clip contradicting a level
    camera (the chain's or the gait's error: stress w45's strict box fit at -8.7 deg) — refused in the
    strict tier too (before 2026-12-18e only in the loose and prior tiers), so the eye-height guess
    follows; the guesses themselves are kept whatever their roll."""
    import keypose_flow.calibration.auto as auto
    sc = scene(*SCENES[0])
    W, H = sc["width"], sc["height"]
    boxes = sc["person_box"].astype(float)
    assert auto_camera(boxes, W, H, stature_m=1.7, static=True).tier == "strict"   # the premise
    real = auto.estimate_camera

    def rolled(*a, **k):
        e = real(*a, **k)
        e.roll_rad = np.radians(9.0)
        return e
    monkeypatch.setattr(auto, "estimate_camera", rolled)
    res = auto_camera(boxes, W, H, stature_m=1.7, static=True)
    assert res.tier == "eye" and res.estimate.success
    assert "horizon_v" in res.warnings[0][2]["assumed"]
