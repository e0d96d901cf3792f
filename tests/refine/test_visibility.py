"""Foreground support of the recovered body against the synthesised background."""
import numpy as np
import pytest

from keypose_flow.refine.diagnostics import DiagnosticSettings
from keypose_flow.refine.visibility import foreground_support, low_support_runs

THRESHOLD, RATIO = DiagnosticSettings().support_threshold, DiagnosticSettings().support_ratio


def _scene(hidden=(), T=20, seed=0):
    rng = np.random.default_rng(seed)
    bg = rng.integers(0, 256, (T, 60, 80, 3), dtype=np.uint8)          # textured background
    frames = bg.copy()
    noise = rng.integers(-40, 41, frames.shape)                        # the mosaic is never exact
    frames = np.clip(frames.astype(int) + noise * (rng.random(frames.shape[:3])[..., None] < 0.3), 0, 255
                     ).astype(np.uint8)
    masks = np.zeros((T, 60, 80), bool)
    masks[:, 15:45, 30:42] = True
    for t in range(T):
        if t not in hidden:
            frames[t, 15:45, 30:42] = (20, 200, 240)                   # the person
    return frames, bg, masks


def test_hidden_frames_have_no_support_and_form_runs():
    frames, bg, masks = _scene(hidden=range(8, 13))
    s = foreground_support(frames, bg, masks, THRESHOLD)
    assert np.all(s[8:13] < 0.1) and np.all(np.delete(s, range(8, 13)) > 0.5)
    runs, med = low_support_runs(s, RATIO, 3)
    assert runs == [(8, 12)] and med > 0.5


def test_the_ring_removes_the_backgrounds_own_mismatch():
    """Without the ring, a badly matching background makes hidden frames look half supported."""
    frames, bg, masks = _scene(hidden=range(8, 13))
    plain = foreground_support(frames, bg, masks, THRESHOLD, ring=(0, 0))
    ringed = foreground_support(frames, bg, masks, THRESHOLD)
    assert plain[10] > 0.15 and ringed[10] < plain[10] - 0.1


def test_short_runs_empty_masks_and_bad_shapes():
    frames, bg, masks = _scene(hidden=(4, 5))
    masks[15] = False
    s = foreground_support(frames, bg, masks, THRESHOLD)
    assert np.isnan(s[15])
    assert low_support_runs(s, RATIO, 3)[0] == []
    assert low_support_runs(s, RATIO, 2)[0] == [(4, 5)]
    assert low_support_runs(np.full(5, np.nan), RATIO, 3)[0] == []
    with pytest.raises(ValueError, match="foreground_support"):
        foreground_support(frames[:, :30], bg, masks, THRESHOLD)


def _support_on_whole_frames(frames, backgrounds, masks, threshold, ring):
    """foreground_support as first written: the difference and the dilations on every whole frame."""
    import cv2
    r0, r1 = ring
    k0 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r0 + 1, 2 * r0 + 1)) if r0 > 0 else None
    k1 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r1 + 1, 2 * r1 + 1)) if r0 > 0 else None
    out = np.full(len(frames), np.nan)
    for t in range(len(frames)):
        m = masks[t]
        if not m.any():
            continue
        diff = np.abs(frames[t].astype(np.int16) - backgrounds[t].astype(np.int16)).max(axis=2) > threshold
        inside = float(diff[m].mean())
        if k0 is None:
            out[t] = inside
            continue
        m8 = m.astype(np.uint8)
        band = (cv2.dilate(m8, k1) > 0) & ~(cv2.dilate(m8, k0) > 0)
        out[t] = inside - (float(diff[band].mean()) if band.any() else 0.0)
    return out


@pytest.mark.parametrize("ring", [(4, 14), (0, 0), (2, 30)])
def test_support_in_the_bodys_box_equals_the_whole_frames(ring):
    import cv2
    rng = np.random.default_rng(0)
    T, H, W = 24, 60, 80
    frames = rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)
    bgs = np.clip(frames.astype(int) + rng.integers(-30, 30, (T, H, W, 3)), 0, 255).astype(np.uint8)
    masks = np.zeros((T, H, W), bool)
    for t in range(T):                                  # bodies inside, cut by every border, and outside
        m8 = np.zeros((H, W), np.uint8)
        cv2.ellipse(m8, (int(rng.integers(-10, W + 10)), int(rng.integers(-10, H + 10))),
                    (int(rng.integers(2, 15)), int(rng.integers(2, 30))), float(rng.uniform(0, 180)), 0, 360, 1, -1)
        masks[t] = m8 > 0
    masks[3] = True
    masks[4] = False
    ref = _support_on_whole_frames(frames, bgs, masks, 20.0, ring)
    np.testing.assert_array_equal(foreground_support(frames, bgs, masks, 20.0, ring), ref)
