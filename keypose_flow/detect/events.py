"""Swing events from dense key-pose scores: the frames of address, top and finish.

A held posture (a golfer at address, or in the finish) matches its template equally well over the
whole hold, so the best-scoring frame of a hold is arbitrary. The events are instants: the address
is the *end* of the address hold (the last frame before the take-away, as the key postures of the
motion capture are defined), the finish the *start* of the finish hold, the top the best frame of the
top between them. From per-frame score curves ``s_k(t)`` (the best hypothesis of key k at frame t):

- ``top = argmax s_top(t)`` over frames that have an address before and a finish after;
- ``address`` = the last frame before ``top`` whose address score is at least ``hold`` × the best
  address score before ``top``;
- ``finish`` = the first frame after ``top`` whose finish score is at least ``hold`` × the best
  finish score after ``top``.

Run the detector with ``temporal_window=0`` to get dense curves.
"""
from __future__ import annotations

import numpy as np

__all__ = ["score_curves", "golf_events"]


def score_curves(hyp: dict, n_frames: int | None = None, smooth: int = 1) -> np.ndarray:
    """Best score of each key posture in each frame, shape (K, T) (0 where none).

    ``smooth``: width of a running maximum over frames (1: none).
    """
    K = len(np.asarray(hyp["key_names"]))
    T = int(n_frames if n_frames is not None else hyp["n_frames"])
    s = np.zeros((K, T))
    np.maximum.at(s, (np.asarray(hyp["key"], np.int64), np.asarray(hyp["frame"], np.int64)),
                  np.asarray(hyp["score"], float))
    if smooth > 1:
        from scipy.ndimage import maximum_filter1d
        s = maximum_filter1d(s, smooth, axis=1, mode="nearest")
    return s


def golf_events(hyp: dict, hold: float = 0.95, keys=("address", "top", "finish")) -> dict:
    """Frames of address, top and finish (see the module docstring).

    Parameters
    ----------
    hyp : dict
        Dense hypotheses (all frames) of a golf detector.
    hold : float
        Fraction of the best score that still counts as holding the posture.
    keys : names of the address, top and finish key postures in ``hyp["key_names"]``

    Returns
    -------
    dict
        ``{"address": int, "top": int, "finish": int}``; ``success`` False (and −1 frames) when a
        key has no hypothesis in the right order.
    """
    names = [str(n) for n in np.asarray(hyp["key_names"]).tolist()]
    missing = [k for k in keys if k not in names]
    if missing:
        raise ValueError(f"golf_events: keys {missing} not in the hypotheses' key_names {names}")
    s = score_curves(hyp)
    a, p, f = (s[names.index(k)] for k in keys)
    T = s.shape[1]
    best_a = np.maximum.accumulate(a)          # best address score up to t
    best_f = np.maximum.accumulate(f[::-1])[::-1]  # best finish score from t on
    ok = (np.concatenate([[0.0], best_a[:-1]]) > 0) & (np.concatenate([best_f[1:], [0.0]]) > 0)
    fail = {"address": -1, "top": -1, "finish": -1, "success": False}
    if not (ok & (p > 0)).any():
        return fail
    top = int(np.argmax(np.where(ok, p, 0.0)))
    ra = a[:top]
    addr = int(np.flatnonzero(ra >= hold * ra.max())[-1])
    rf = f[top + 1:]
    fin = top + 1 + int(np.flatnonzero(rf >= hold * rf.max())[0])
    return {"address": addr, "top": top, "finish": fin, "success": True, "n_frames": T}
