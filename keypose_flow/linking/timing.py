"""When exactly a retained key posture happened: the centroid of its response peak in time.

The chamfer detector's score of a key posture does not peak on a single frame: its per-frame best
oscillates from frame to frame, and a detection 3–4 frames early (a neighbouring template view, or the
t − 1 / t + 1 slots of the spatio-temporal template matching a shifted phase) often scores as high as
the one on the key posture. The linker's programme chooses *which* response chain is the walk; the
frame it keeps from each response is then whichever single frame fitted the chain's gaps best, which on
the walking eval scenes was 3–4 frames off a true key posture in 2 of 52 retained detections (05_01 s0:
responses at 201 and 206 around the key at 204, the chain took 201).

:func:`refine_key_times` re-estimates the time of each retained detection as the centroid of the
responses around it that belong to the same detection — same key, heading within ``heading_tol`` of
the retained one (the mirror posture is excluded), ground position within ``max_dist`` — weighted by
how far each frame's best such response rises above the linker's typical good score ``b_ref``. This is
sub-sample peak localisation (the centroid of a peak above its noise floor), not a change of the chain:
which detections are retained is the programme's decision alone.
"""
from __future__ import annotations

import numpy as np

from keypose_flow.linking.common import wrap_angle

__all__ = ["refine_key_times"]


def refine_key_times(frame: np.ndarray, xy: np.ndarray, heading: np.ndarray, key: np.ndarray,
                     hyp_frame: np.ndarray, hyp_xy: np.ndarray, hyp_heading: np.ndarray,
                     hyp_key: np.ndarray, hyp_score: np.ndarray, b_ref: float, window: float,
                     heading_tol: float = np.pi / 4, max_dist: float = 0.5
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Key times of retained detections from the centroid of their response peaks.

    Parameters
    ----------
    frame, xy, heading, key : ndarray of shape (K,), (K, 2), (K,), (K,)
        The retained detections: frames, ground positions (metres), headings (radians, in the same
        convention as ``hyp_heading``) and key-posture indices.
    hyp_frame, hyp_xy, hyp_heading, hyp_key, hyp_score : ndarray of shape (N,), (N, 2), (N,), (N,), (N,)
        Every hypothesis the linker saw (non-finite positions or headings are ignored).
    b_ref : float
        The score of a typical good detection; a frame weighs ``max(best score − b_ref, 0)``.
    window : float
        Half-width of the peak, frames (hypotheses farther in time are another response).
    heading_tol : float
        Largest heading difference to the retained detection, radians.
    max_dist : float
        Largest ground distance to the retained detection, metres.

    Returns
    -------
    time : ndarray of shape (K,), float
        Centroid key times, frames (the retained frame where no other response qualifies).
    frame : ndarray of shape (K,), int
        ``time`` rounded.
    xy : ndarray of shape (K, 2)
        Ground positions at the refined times: the same weighted centroid of the responses' positions.
    """
    frame = np.asarray(frame, int)
    xy = np.asarray(xy, float)
    K = len(frame)
    t_out, xy_out = frame.astype(float), xy.copy()
    if K == 0 or window <= 0:
        return t_out, frame.copy(), xy_out
    hf, hxy = np.asarray(hyp_frame, int), np.asarray(hyp_xy, float)
    hh, hk, hs = np.asarray(hyp_heading, float), np.asarray(hyp_key, int), np.asarray(hyp_score, float)
    ok = np.all(np.isfinite(hxy), 1) & np.isfinite(hh) & np.isfinite(hs)
    for i in range(K):
        m = ok & (np.abs(hf - frame[i]) <= window) & (hk == key[i]) \
            & (np.abs(wrap_angle(hh - heading[i])) <= heading_tol) \
            & (np.hypot(*(hxy - xy[i]).T) <= max_dist)
        idx = np.flatnonzero(m)
        if not len(idx):
            continue
        # one response per frame: the best qualifying hypothesis of that frame
        idx = idx[np.lexsort((-hs[idx], hf[idx]))]
        idx = idx[np.r_[True, np.diff(hf[idx]) > 0]]
        w = np.maximum(hs[idx] - b_ref, 0.0)
        if w.sum() <= 0:
            continue
        t_out[i] = float(np.sum(w * hf[idx]) / w.sum())
        xy_out[i] = np.sum(w[:, None] * hxy[idx], 0) / w.sum()
    return t_out, np.rint(t_out).astype(int), xy_out
