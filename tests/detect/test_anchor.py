"""The continuous scale and anchor refinement of the detections (keypose_flow/detect/anchor.py)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from keypose_flow.detect.anchor import refine_anchors, refine_one
from keypose_flow.detect.detector import DetectorConfig, anchor_refine_on, detect, frame_distances

from .detect_shapes import clutter_frame, paste, stick_figure, toy_bank


def _scene(h: int, at=(160, 200), seed=2, n=3):
    """``n`` cluttered frames with a stick figure of height ``h`` px standing at ``at``."""
    rng = np.random.default_rng(seed)
    bg = clutter_frame(rng, n_lines=10)
    frames = []
    for sp in (0.1,) * n:
        f = bg.copy()
        m, a = stick_figure(h, sp)
        paste(f, m, a, at)
        frames.append(f)
    return np.stack(frames)


@pytest.mark.parametrize("h_person", [92, 72])
def test_refinement_recovers_the_scale_and_the_ground_anchor(h_person):
    """A person 15 % larger (or 10 % smaller) than the only template: the discrete match leaves the
    anchor 5–7 px off, the refinement puts it within 2 px and finds her scale within 5 % (the stick
    figure's limbs do not scale exactly, and an edge lies half a pixel outside the mask's contour)."""
    bank = toy_bank(heights=(80,), spreads=(0.1, 0.1, 0.1))
    at = (160, 200)
    frames = _scene(h_person, at)
    cfg = DetectorConfig(top_k=1, temporal_window=0, anchor_refine="off")
    hyp = detect(frames[1:2], bank, cfg)
    x0, y0 = hyp["u"][0], hyp["v"][0]
    D = np.concatenate([frame_distances(f, bank.n_bins, cfg) for f in frames])
    p = bank.points
    x, y, r, cost = refine_one(D, p.dx, p.dy, p.channel, p.weight, int(x0), int(y0), cfg.tau, 0.25, 0.8, 1.35)
    assert abs(y0 - at[1]) >= 4                      # the size mismatch moved the discrete anchor
    assert abs(x - at[0]) <= 1.0 and abs(y - at[1]) <= 2.0
    assert abs(y - at[1]) < abs(y0 - at[1]) / 2.5
    assert r == pytest.approx(h_person / 80, rel=0.05)
    assert cost < hyp["distance"][0]


def test_refinement_stays_within_its_bounds():
    bank = toy_bank(heights=(80,), spreads=(0.1, 0.1, 0.1))
    frames = _scene(110)                             # 1.375 times the template
    cfg = DetectorConfig()
    D = np.concatenate([frame_distances(f, bank.n_bins, cfg) for f in frames])
    p = bank.points
    _, _, r, _ = refine_one(D, p.dx, p.dy, p.channel, p.weight, 160, 195, cfg.tau, 0.25, 0.9, 1.2)
    assert 0.9 - 1e-9 <= r <= 1.2 + 1e-9


def test_detect_refines_where_hypotheses_stand_not_which_are_kept():
    """anchor_refine changes u, v and height_px only: the same frames, templates and scores."""
    bank = toy_bank(heights=(70, 80), spreads=(0.1, 0.1, 0.1))
    frames = _scene(92, n=5)
    off = detect(frames, bank, DetectorConfig(top_k=2, anchor_refine="off"))
    on = detect(frames, bank, DetectorConfig(top_k=2, anchor_refine="on"))
    for k in ("frame", "template", "score", "distance", "scale", "view"):
        np.testing.assert_array_equal(on[k], off[k])
    assert not np.allclose(on["v"], off["v"])
    best = np.argmax(on["score"])
    assert abs(on["v"][best] - 200) < abs(off["v"][best] - 200)
    assert on["height_px"][best] > off["height_px"][best]


def test_refinement_reports_in_the_original_pixels_when_resized():
    bank = toy_bank(heights=(80,), spreads=(0.1, 0.1, 0.1))
    big = _scene(92, at=(160, 200))
    cfg = DetectorConfig(top_k=1, temporal_window=0, anchor_refine="on")
    base = detect(big, bank, cfg)
    import cv2
    up = np.stack([cv2.resize(f, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_LINEAR) for f in big])
    res = detect(up, bank, dataclasses.replace(cfg, resize=0.5))
    i, j = np.argmax(base["score"]), np.argmax(res["score"])
    assert abs(res["v"][j] - (2 * base["v"][i] + 0.5)) <= 2.0
    assert res["height_px"][j] == pytest.approx(2 * base["height_px"][i], rel=0.06)


def test_refine_anchors_with_no_hypotheses():
    bank = toy_bank(heights=(80,))
    x, y, r = refine_anchors(lambda t: None, 3, bank.points, np.zeros(0, int), np.zeros(0, int),
                             np.zeros(0), np.zeros(0), 12.0)
    assert len(x) == len(y) == len(r) == 0


def test_anchor_refine_is_off_by_default_and_follows_the_activity():
    bank = toy_bank(heights=(80,))
    walking = dataclasses.replace(bank, activity="walking")
    golf = dataclasses.replace(bank, activity="golf")
    assert not anchor_refine_on(DetectorConfig(), walking)           # off by default
    assert not anchor_refine_on(DetectorConfig(anchor_refine="activity"), bank)   # a toy bank
    assert anchor_refine_on(DetectorConfig(anchor_refine="on"), bank)
    assert anchor_refine_on(DetectorConfig(anchor_refine="activity"), walking)
    assert not anchor_refine_on(DetectorConfig(anchor_refine="activity"), golf)
    assert not anchor_refine_on(DetectorConfig(anchor_refine="off"), walking)
    with pytest.raises(ValueError, match="anchor_refine"):
        anchor_refine_on(DetectorConfig(anchor_refine="sometimes"), walking)
