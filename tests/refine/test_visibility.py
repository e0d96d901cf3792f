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
