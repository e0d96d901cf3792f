"""Hypotheses on the person's track (the core of ``filter/person_track``)."""
from __future__ import annotations

import numpy as np

from ..person_config import OnTrackConfig

__all__ = ["OnTrackConfig", "PER_HYPOTHESIS", "on_track", "subset_hypotheses", "hold_boxes"]

#: arrays of a hypotheses artefact indexed by hypothesis (docs/ARCHITECTURE.md)
PER_HYPOTHESIS = ("frame", "u", "v", "scale", "height_px", "view", "view_angle", "key", "score",
                  "distance", "alpha", "template")


def hold_boxes(boxes: np.ndarray, hold: int) -> np.ndarray:
    """Boxes (T, 4) with NaN runs filled from the nearest finite frame when it is at most ``hold``
    frames away."""
    b = np.asarray(boxes, float).copy()
    ok = np.isfinite(b).all(axis=1)
    if not ok.any() or hold <= 0:
        return b
    idx = np.flatnonzero(ok)
    t = np.arange(len(b))
    j = np.clip(np.searchsorted(idx, t), 0, len(idx) - 1)
    jm = np.clip(j - 1, 0, len(idx) - 1)
    near = np.where(np.abs(idx[j] - t) <= np.abs(idx[jm] - t), idx[j], idx[jm])
    fill = ~ok & (np.abs(near - t) <= hold)
    b[fill] = b[near[fill]]
    return b


def on_track(hyp: dict, boxes: np.ndarray, cfg: OnTrackConfig | None = None) -> np.ndarray:
    """Which hypotheses lie on the person's track.

    Parameters
    ----------
    hyp : dict
        Hypotheses: ``frame``, ``u``, ``v`` (ground anchor, pixels), ``height_px`` (template height).
    boxes : ndarray of shape (T, 4)
        The person's box per frame in the same pixels, NaN where not found.
    cfg : OnTrackConfig, optional

    Returns
    -------
    ndarray of shape (N,) bool
    """
    cfg = cfg or OnTrackConfig()
    f = np.asarray(hyp["frame"], int)
    if len(f) == 0:
        return np.zeros(0, bool)
    b = hold_boxes(boxes, cfg.hold_frames)
    if f.max() >= len(b) or f.min() < 0:
        raise ValueError(f"on_track: hypothesis frames reach {f.max()}, the track has {len(b)} frames")
    bb = b[f]
    u, v = np.asarray(hyp["u"], float), np.asarray(hyp["v"], float)
    w, h = bb[:, 2] - bb[:, 0], bb[:, 3] - bb[:, 1]
    inside_u = (u >= bb[:, 0] - cfg.margin_u * w) & (u <= bb[:, 2] + cfg.margin_u * w)
    inside_v = np.abs(v - bb[:, 3]) <= cfg.margin_v * h
    ok = np.isfinite(bb).all(axis=1) & inside_u & inside_v
    if "height_px" in hyp:
        hp = np.asarray(hyp["height_px"], float)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = hp / h
        ok &= (r <= cfg.height_ratio) & (r >= 1.0 / cfg.height_ratio)
    return ok


def subset_hypotheses(hyp: dict, keep: np.ndarray) -> dict:
    """The hypotheses artefact restricted to ``keep`` (per-hypothesis arrays sliced, the rest copied)."""
    keep = np.asarray(keep, bool)
    n = len(keep)
    out = {}
    for k, v in hyp.items():
        if k in PER_HYPOTHESIS and isinstance(v, np.ndarray) and len(v) == n:
            out[k] = v[keep]
        else:
            out[k] = v
    return out
