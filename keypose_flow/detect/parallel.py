"""The detector's frame loop split over the cores (:func:`keypose_flow.parallel.map_chunks`).

Each chunk of frames ``[lo, hi)`` (at most :data:`MAX_CHUNK` frames, so a long lazy clip is never read
whole) is matched in a worker process with its context frames ``lo − 1`` and ``hi`` (the
spatio-temporal slots t−1, t, t+1), so the concatenated matches equal those of the one-process loop
exactly: the detector's output does not depend on the number of workers.
Within a person track (:func:`match_regions_chunked`) each chunk also takes its frames' search windows
and template sets; its context frames get no templates, so they are read (slots) but not matched.
Processes, not threads: the coarse pass issues thousands of short OpenCV calls per frame from Python,
which holds the GIL between them.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..parallel import map_chunks

__all__ = ["match_video_chunked", "match_regions_chunked", "MAX_CHUNK"]

#: frames per chunk at most: a chunk of a lazy (long) clip is read into memory (~60 MB at 320x240)
MAX_CHUNK = 256


def _chunk(lo: int, hi: int, frames, bank, cfg, norm: np.ndarray, group: np.ndarray) -> dict:
    """Matches of frames ``[lo, hi)`` with ``frame`` in the whole video's numbering."""
    from .detector import _match_video
    T = len(frames)
    a, b = max(lo - 1, 0), min(hi + 1, T)
    sub = frames[a:b]
    out = _match_video(sub, bank, cfg, norm, group, ts=range(lo - a, hi - a))
    out["frame"] = np.asarray(out["frame"], np.int64) + a
    return out


def match_video_chunked(frames, bank, cfg, norm: np.ndarray, group: np.ndarray,
                        progress: Callable | None = None, jobs: int | None = None, min_chunk: int = 16
                        ) -> dict[str, np.ndarray]:
    """``detector._match_video`` over chunks of frames in worker processes; the same arrays.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8
    bank, cfg, norm, group
        As :func:`keypose_flow.detect.detector._match_video` takes them.
    progress : callable, optional
        Wraps the iterator of finished chunks.
    jobs : int, optional
        Workers (default :func:`keypose_flow.parallel.frame_jobs`).
    min_chunk : int
        Frames per chunk at least (shorter videos run in this process).

    Returns
    -------
    dict of ndarray
        ``frame``, ``x``, ``y``, ``template``, ``distance`` (concatenated in frame order).
    """
    T = len(frames)
    lazy = hasattr(frames, "iter_chunks") and hasattr(frames, "shape")   # the engine's LazyArray: each
    if not isinstance(frames, np.ndarray) and not lazy:  # worker reads its own chunk; a list: one process
        from .detector import _match_video
        return _match_video(frames, bank, cfg, norm, group, progress)
    parts = map_chunks(_chunk, T, (frames, bank, cfg, norm, group), jobs=jobs, min_chunk=min_chunk,
                       progress=progress, max_chunk=MAX_CHUNK)
    keys = ("frame", "x", "y", "template", "distance")
    if not parts:
        return {k: np.zeros(0) for k in keys}
    nonempty = [p for p in parts if len(p["frame"])]
    return {k: (np.concatenate([p[k] for p in nonempty]) if nonempty else np.zeros(0)) for k in keys}


def _region_chunk(lo: int, hi: int, frames, bank, cfg, norm: np.ndarray, group: np.ndarray, windows: np.ndarray,
                  tsets: list) -> dict:
    """``detector._match_regions`` of frames ``[lo, hi)`` (whole video's numbering); the context frames
    ``lo − 1`` and ``hi`` serve as slots only (no templates: not matched)."""
    from .detector import _match_regions
    T = len(frames)
    a, b = max(lo - 1, 0), min(hi + 1, T)
    empty = np.zeros(0, np.int64)
    ts = [tsets[t] if lo <= t < hi else empty for t in range(a, b)]
    out = _match_regions(frames[a:b], bank, cfg, norm, group, None, (windows[a:b], ts))
    out["frame"] = np.asarray(out["frame"], np.int64) + a
    return out


def match_regions_chunked(frames, bank, cfg, norm: np.ndarray, group: np.ndarray, progress: Callable | None,
                          regions: tuple, jobs: int | None = None, min_chunk: int = 16) -> dict[str, np.ndarray]:
    """``detector._match_regions`` (the search within the person's boxes) over chunks of frames in worker
    processes; the same arrays as the one-process loop.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8, or the engine's LazyArray
    bank, cfg, norm, group, progress
        As :func:`keypose_flow.detect.detector._match_regions` takes them (``progress`` wraps the
        finished chunks here).
    regions : (windows (T, 4), list of T template index arrays)
        From :func:`keypose_flow.detect.detector.search_regions`.
    jobs, min_chunk
        As :func:`match_video_chunked`.

    Returns
    -------
    dict of ndarray
        ``frame``, ``x``, ``y``, ``template``, ``distance`` (concatenated in frame order).
    """
    T = len(frames)
    windows, tsets = regions
    lazy = hasattr(frames, "iter_chunks") and hasattr(frames, "shape")
    if not isinstance(frames, np.ndarray) and not lazy:
        from .detector import _match_regions
        return _match_regions(frames, bank, cfg, norm, group, progress, regions)
    parts = map_chunks(_region_chunk, T, (frames, bank, cfg, norm, group, np.asarray(windows), list(tsets)),
                       jobs=jobs, min_chunk=min_chunk, progress=progress, max_chunk=MAX_CHUNK)
    keys = ("frame", "x", "y", "template", "distance")
    nonempty = [p for p in parts if len(p["frame"])]
    return {k: (np.concatenate([p[k] for p in nonempty]) if nonempty else np.zeros(0)) for k in keys}
