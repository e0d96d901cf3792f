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
