"""Where the person stands still: frame-difference motion in the person's box, and its still runs.

A golfer holds still at address (the key frame is the last still frame before the takeaway) and again at
the finish (from its first still frame). The chamfer scores alone do not show a hold on real video: on
the GolfDB clip the address templates score 0.50–0.53 in the hold (frames 0–70) and 0.54–0.56 at the
impact (148), and their score-based hold (``hold_ratio``) ran on into the takeaway up to frame 96. The
image differences do show it: the fraction of the golfer's box that changes between frames is 0–0.6 %
in the address hold and 2–7 % in the swing.

The pixel threshold follows the video's noise (4 √2 σ, σ from the median absolute frame difference of
the whole frame, at least 8 grey levels), and a frame is *still* when its motion is below
``m_5 + fraction · (m_90 − m_5)`` of the video's 5th and 90th percentiles: on the synthetic swings
(σ ≈ 3 levels) motion is ~1 % still and 2–6 % moving, on the real clip 0–0.6 % and 2–7 %, so a fixed
threshold would not fit both.
"""
from __future__ import annotations

import numpy as np

__all__ = ["box_motion", "still_runs", "moving_before_after"]


def box_motion(frames: np.ndarray, box: tuple[int, int, int, int], min_threshold: float = 8.0) -> np.ndarray:
    """Fraction of the pixels of ``box`` that change between consecutive frames.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W) or (T, H, W, 3), uint8 or float, grey levels 0–255
    box : (x0, y0, x1, y1)
        Pixel box (clipped to the image), the person's region.
    min_threshold : float
        Smallest per-pixel change counted, grey levels.

    Returns
    -------
    motion : ndarray of shape (T,)
        ``motion[t]`` compares frame t with frame t − 1 (``motion[0] = motion[1]``).
    """
    fr = np.asarray(frames)
    if fr.ndim == 4:
        fr = fr.mean(-1, dtype=np.float32)
    if fr.ndim != 3 or len(fr) < 2:
        raise ValueError(f"box_motion: frames must be (T, H, W[, 3]) with T >= 2, got {np.shape(frames)}")
    T, H, W = fr.shape
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    x0, x1 = max(min(x0, W - 1), 0), max(min(x1, W), 1)
    y0, y1 = max(min(y0, H - 1), 0), max(min(y1, H), 1)
    if x1 <= x0 or y1 <= y0:
        raise ValueError(f"box_motion: empty box {box} in a {W}×{H} image")
    crops, sig = [], np.empty(T - 1)
    for t in range(1, T):               # one frame pair at a time: a (T, H, W) float difference is large
        d = np.abs(fr[t].astype(np.float32) - fr[t - 1].astype(np.float32))
        sig[t - 1] = 1.4826 * np.median(d[::4, ::4]) / np.sqrt(2.0)
        crops.append(d[y0:y1, x0:x1].astype(np.float16))
    tau = max(4.0 * np.sqrt(2.0) * float(np.median(sig)), float(min_threshold))
    m = np.empty(T)
    m[1:] = [float((c > tau).mean()) for c in crops]
    m[0] = m[1]
    return m


def still_runs(motion: np.ndarray, fps: float, fraction: float = 0.25, min_duration: float = 0.25
               ) -> list[tuple[int, int]]:
    """Runs of still frames, ``[(first, last), ...]`` (inclusive), lasting at least ``min_duration`` s.

    A frame is still when ``motion < m_5 + fraction · (m_90 − m_5)`` (percentiles over the video).
    """
    m = np.asarray(motion, float)
    if m.ndim != 1 or len(m) == 0 or not np.all(np.isfinite(m)):
        raise ValueError("still_runs: motion must be a finite 1-D array")
    lo, hi = np.percentile(m, [5, 90])
    if hi - lo <= 1e-9:          # no motion contrast: nothing tells a hold from the rest
        return []
    still = m < lo + fraction * (hi - lo)
    edges = np.diff(np.r_[0, still.astype(int), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    keep = (ends - starts + 1) >= max(min_duration * fps, 1.0)
    return [(int(a), int(b)) for a, b in zip(starts[keep], ends[keep])]


def moving_before_after(motion: np.ndarray, fps: float, window: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """How much the person moves in the ``window`` seconds before and after each frame, 0 (as still as
    the video's 5th motion percentile) to 1 (its 90th or more).

    Returns
    -------
    before, after : ndarray of shape (T,)
        Mean normalised motion over frames [t − n, t] and [t, t + n], n = round(window · fps).
    """
    m = np.asarray(motion, float)
    lo, hi = np.percentile(m, [5, 90])
    r = np.clip((m - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    n = max(int(round(window * fps)), 1)
    c = np.r_[0.0, np.cumsum(r)]
    t = np.arange(len(r))
    a0, b1 = np.maximum(t - n, 0), np.minimum(t + n, len(r) - 1)
    before = (c[t + 1] - c[a0]) / (t + 1 - a0)
    after = (c[b1 + 1] - c[t]) / (b1 + 1 - t)
    return before, after
