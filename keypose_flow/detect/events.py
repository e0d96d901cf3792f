"""Swing events from dense key-pose scores: the frames of address, top and finish.

The detector scores every frame against every key posture; a swing is one address, then one top,
then one finish, with gaps the training swings bound. :func:`golf_events` picks the best such
triple from the per-frame score curves (:func:`score_curves`). A held posture (a golfer standing at
address, or holding the finish) matches its template about equally well over the whole hold, so the
frame chosen inside a hold is only as good as the score differences there.

Run the detector with ``temporal_window=0`` to get dense curves.
"""
from __future__ import annotations

import numpy as np

__all__ = ["score_curves", "golf_events"]


def score_curves(hyp: dict, n_frames: int | None = None, smooth: int = 1,
                 select: np.ndarray | None = None) -> np.ndarray:
    """Best score of each key posture in each frame, shape (K, T) (0 where none).

    ``smooth``: width of a running maximum over frames (1: none); ``select``: a boolean mask of
    the hypotheses to use.
    """
    K = len(np.asarray(hyp["key_names"]))
    T = int(n_frames if n_frames is not None else hyp["n_frames"])
    s = np.zeros((K, T))
    sel = np.ones(len(hyp["frame"]), bool) if select is None else np.asarray(select, bool)
    np.maximum.at(s, (np.asarray(hyp["key"], np.int64)[sel], np.asarray(hyp["frame"], np.int64)[sel]),
                  np.asarray(hyp["score"], float)[sel])
    if smooth > 1:
        from scipy.ndimage import maximum_filter1d
        s = maximum_filter1d(s, smooth, axis=1, mode="nearest")
    return s


def golf_events(hyp: dict, fps: float, durations: tuple[float, float] = (1.9, 2.3),
                key_phases: tuple[float, float, float] = (0.0, 0.45, 1.0),
                slack: tuple[float, float] = (0.5, 2.5),
                keys=("address", "top", "finish"), orientation: np.ndarray | None = None,
                bin_width: float = np.pi / 4, hold: float = 0.0,
                _norm: np.ndarray | None = None) -> dict:
    """Frames of address, top and finish of one swing.

    Maximises ``z_a(a) + z_p(p) + z_f(f)`` over frames ``a < p < f``, where ``z_k`` is key k's
    per-frame best score divided by its best over the video, subject to the swing's timing: the
    gaps ``p − a`` and ``f − p`` lie within ``slack`` times the range the training swings give
    (``durations`` × phase differences of ``key_phases``). One pass of dynamic programming over
    the frames (vectorised running maxima), no search over triples.

    Parameters
    ----------
    hyp : dict
        Dense hypotheses (run the detector with ``temporal_window=0``).
    fps : float
        Frame rate of the video.
    durations : (float, float)
        Shortest and longest training swing, seconds (``MotionModel.train_durations``).
    key_phases : (float, float, float)
        Phases of address, top and finish in the model.
    slack : (float, float)
        Factors on the shortest and longest gaps.
    keys : names of the address, top and finish key postures in ``hyp["key_names"]``
    orientation : ndarray of shape (N,), optional
        Per hypothesis, the direction the golfer's body frame faces as seen from the camera:
        ``view_angle − posture_heading`` of its template (a golfer turns his hips, not his stance).
        When given, the three key postures must agree on it (same bin of ``bin_width``), which
        rejects, e.g., a top seen from the front inside a finish seen from the back.
    bin_width : float
        Radians.
    hold : float
        Seconds a golfer holds address before the take-away and the finish after the swing: the
        address score of frame a is averaged over ``[a − hold, a]`` and the finish score of f over
        ``[f, f + hold]``, so that the end of a still address and the start of a still finish win
        over one-frame look-alikes in the swing (0: no averaging).

    Returns
    -------
    dict
        ``address``, ``top``, ``finish`` (frames), ``score`` (the sum of z, at most 3) and
        ``success`` (False, frames −1, when no triple satisfies the timing).
    """
    names = [str(n) for n in np.asarray(hyp["key_names"]).tolist()]
    missing = [k for k in keys if k not in names]
    if missing:
        raise ValueError(f"golf_events: keys {missing} not in the hypotheses' key_names {names}")
    if orientation is not None:
        norm = score_curves(hyp).max(axis=1, keepdims=True)
        b = np.round(np.mod(np.asarray(orientation, float), 2 * np.pi) / bin_width).astype(int)
        b %= int(round(2 * np.pi / bin_width))
        best = None
        for v in np.unique(b):  # over orientation bins (eight)
            sub = {k: (np.asarray(x)[b == v] if isinstance(x, np.ndarray) and x.ndim and
                       len(x) == len(b) else x) for k, x in hyp.items()}
            r = golf_events(sub, fps, durations, key_phases, slack, keys, hold=hold, _norm=norm)
            if r["success"] and (best is None or r["score"] > best["score"]):
                best = {**r, "orientation_bin": int(v)}
        return best if best is not None else {"address": -1, "top": -1, "finish": -1,
                                              "score": 0.0, "success": False}
    s = score_curves(hyp)
    norm = s.max(axis=1, keepdims=True) if _norm is None else _norm
    z = s / np.maximum(norm, 1e-12)
    za, zp, zf = (z[names.index(k)] for k in keys)
    T = z.shape[1]
    w = int(round(hold * fps))
    if w > 0:
        c = np.concatenate([[0.0], np.cumsum(za)])
        lo = np.maximum(np.arange(T) - w, 0)
        za = (c[np.arange(T) + 1] - c[lo]) / (np.arange(T) + 1 - lo)
        c = np.concatenate([[0.0], np.cumsum(zf)])
        hi = np.minimum(np.arange(T) + w + 1, T)
        zf = (c[hi] - c[np.arange(T)]) / (hi - np.arange(T))
    d0, d1 = durations
    gaps = []
    for i in range(2):
        dphi = key_phases[i + 1] - key_phases[i]
        lo = max(1, int(np.floor(slack[0] * d0 * dphi * fps)))
        hi = max(lo, int(np.ceil(slack[1] * d1 * dphi * fps)))
        gaps.append((lo, hi))
    fail = {"address": -1, "top": -1, "finish": -1, "score": 0.0, "success": False}

    def best_before(v, lo, hi):
        """For each frame p: max and argmax of v over frames p − hi … p − lo."""
        out = np.full(T, -np.inf)
        arg = np.full(T, -1)
        for g in range(lo, hi + 1):  # over allowed gaps (tens), each a vector operation
            cand = np.full(T, -np.inf)
            cand[g:] = v[:T - g]
            better = cand > out
            out[better] = cand[better]
            arg[better] = (np.arange(T) - g)[better]
        return out, arg

    ba, aa = best_before(za, *gaps[0])            # best address before each top
    tp = np.where(np.isfinite(ba), ba + zp, -np.inf)
    bt, at = best_before(tp, *gaps[1])            # best (address, top) before each finish
    total = np.where(np.isfinite(bt), bt + zf, -np.inf)
    if not np.isfinite(total).any():
        return fail
    f = int(np.argmax(total))
    p = int(at[f])
    a = int(aa[p])
    return {"address": a, "top": p, "finish": f, "score": float(total[f]), "success": True}
