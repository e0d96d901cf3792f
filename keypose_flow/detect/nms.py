"""Greedy non-maximum suppression of detections in the image and in time.

Both functions loop over detections sorted by score (a few hundred per frame), never over pixels.
"""
from __future__ import annotations

import numpy as np

__all__ = ["spatial_nms", "temporal_nms"]


def spatial_nms(x: np.ndarray, y: np.ndarray, score: np.ndarray, radius: np.ndarray | float,
                group: np.ndarray | None = None, max_keep: int | None = None) -> np.ndarray:
    """Keep detections that have no better one within ``radius`` pixels in the same group.

    Parameters
    ----------
    x, y : ndarray of shape (M,)
        Positions, pixels.
    score : ndarray of shape (M,)
        Higher is better.
    radius : float or ndarray of shape (M,)
        Suppression radius around each kept detection, pixels.
    group : ndarray of shape (M,), optional
        Detections of different groups never suppress each other (e.g. view × key).
    max_keep : int, optional
        Stop after this many kept detections.

    Returns
    -------
    keep : ndarray of int
        Indices of the kept detections, best first.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    score = np.asarray(score, float)
    M = len(score)
    rad = np.broadcast_to(np.asarray(radius, float), (M,))
    g = np.zeros(M, np.int64) if group is None else np.asarray(group)
    order = np.argsort(-score, kind="stable")
    alive = np.ones(M, bool)
    keep = []
    for i in order:  # over detections
        if not alive[i]:
            continue
        keep.append(i)
        if max_keep is not None and len(keep) >= max_keep:
            break
        near = ((x - x[i]) ** 2 + (y - y[i]) ** 2 <= rad[i] ** 2) & (g == g[i])
        alive &= ~near
    return np.asarray(keep, np.int64)


def temporal_nms(frame: np.ndarray, x: np.ndarray, y: np.ndarray, score: np.ndarray,
                 window: int, radius: np.ndarray | float,
                 group: np.ndarray | None = None) -> np.ndarray:
    """Keep detections that are the best of their group within ±``window`` frames and ``radius``.

    A key posture lasts one instant: its spatio-temporal template scores best at the key frame and a
    little worse on the frames around it. Keeping only the temporal local maxima turns a run of
    similar detections into one.

    Parameters
    ----------
    frame : ndarray of shape (N,), int
    x, y : ndarray of shape (N,)
        Positions, pixels.
    score : ndarray of shape (N,)
        Higher is better.
    window : int
        Half-width of the temporal neighbourhood, frames.
    radius : float or ndarray of shape (N,)
        Spatial neighbourhood, pixels.
    group : ndarray of shape (N,), optional
        Only detections of the same group compete (e.g. key posture).

    Returns
    -------
    keep : ndarray of int, sorted
    """
    frame = np.asarray(frame, np.int64)
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    score = np.asarray(score, float)
    N = len(score)
    rad = np.broadcast_to(np.asarray(radius, float), (N,))
    g = np.zeros(N, np.int64) if group is None else np.asarray(group)
    order = np.argsort(-score, kind="stable")
    alive = np.ones(N, bool)
    keep = []
    by_frame = np.argsort(frame, kind="stable")
    fs = frame[by_frame]
    for i in order:  # over detections
        if not alive[i]:
            continue
        keep.append(i)
        lo, hi = np.searchsorted(fs, [frame[i] - window, frame[i] + window + 1])
        j = by_frame[lo:hi]
        near = ((x[j] - x[i]) ** 2 + (y[j] - y[i]) ** 2 <= rad[i] ** 2) & (g[j] == g[i])
        alive[j[near]] = False
    return np.sort(np.asarray(keep, np.int64))
