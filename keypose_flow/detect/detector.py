"""The key-pose detector: oriented chamfer matching of a template bank over a video.

For every frame t: Canny edges and orientations, one truncated distance transform per orientation
bin (computed once per frame and reused for the three slots t−1, t, t+1 of its neighbours); coarse-
to-fine matching of every template (:func:`.chamfer.match_stack`); spatial non-maximum suppression
within each (key posture, view) group; then, over the whole video, temporal non-maximum suppression
(a key posture is an instant: keep the best of each group within ±``temporal_window`` frames) and the
``top_k`` best per frame. Frames may be resized first (``resize``) so that people fit the bank's
scales; positions are reported in the original pixels.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable, Iterable

import cv2
import numpy as np

from .chamfer import match_frames, padding_for, prepare_frame
from .distance import oriented_distance_transforms
from .edges import oriented_edges
from .nms import spatial_nms, temporal_nms
from .templates import TemplateBank

__all__ = ["DetectorConfig", "frame_distances", "detect", "empty_hypotheses"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DetectorConfig:
    """Parameters of :func:`detect`.

    Attributes
    ----------
    tau : float
        Distance truncation, pixels.
    bin_penalty : float
        Cost of a neighbouring orientation bin, pixels.
    canny_low, canny_high : float
        Canny thresholds.
    blur_sigma : float
        Pre-smoothing, pixels.
    min_edge_length : int
        Edge fragments shorter than this many pixels are dropped (ground texture, noise).
    stride : int
        Coarse anchor stride, pixels.
    per_template : int
        Coarse minima per template refined.
    max_candidates : int
        Candidates refined per frame.
    nms_radius : float
        Spatial suppression radius as a fraction of the template height.
    per_frame : int
        Hypotheses kept per frame after spatial suppression (before temporal suppression).
    temporal_window : int
        Temporal suppression half-width, frames (0 disables).
    top_k : int
        Hypotheses kept per frame at the end.
    max_distance : float
        Hypotheses at or above this distance (pixels) are dropped.
    resize : float
        Scale applied to the frames before detection (1 = none).
    """

    tau: float = 12.0
    bin_penalty: float = 3.0
    canny_low: float = 20.0
    canny_high: float = 50.0
    blur_sigma: float = 1.0
    min_edge_length: int = 0
    stride: int = 4
    per_template: int = 2
    max_candidates: int = 400
    nms_radius: float = 0.3
    per_frame: int = 30
    temporal_window: int = 3
    top_k: int = 5
    max_distance: float = 8.0
    resize: float = 1.0


def frame_distances(frame: np.ndarray, n_bins: int, cfg: DetectorConfig) -> np.ndarray:
    """Oriented truncated distance transforms of one frame, (n_bins, H, W) float32 pixels."""
    e, b = oriented_edges(frame, n_bins, cfg.canny_low, cfg.canny_high, cfg.blur_sigma,
                          cfg.min_edge_length)
    return oriented_distance_transforms(e, b, n_bins, cfg.tau, cfg.bin_penalty)


def empty_hypotheses(n_frames: int, key_names: Iterable[str], m: int) -> dict:
    """A hypotheses artefact with no detections."""
    z = np.zeros(0)
    zi = np.zeros(0, np.int64)
    return {"frame": zi, "u": z, "v": z, "scale": zi, "height_px": z, "view": zi,
            "view_angle": z, "key": zi, "score": z, "distance": z, "alpha": np.zeros((0, m)),
            "template": zi, "n_frames": int(n_frames),
            "key_names": np.array(list(key_names), dtype=str)}


def detect(frames: np.ndarray, bank: TemplateBank, cfg: DetectorConfig = DetectorConfig(),
           progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Detect key postures in a video.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR (or a sequence of such frames)
    bank : TemplateBank
    cfg : DetectorConfig
    progress : callable, optional
        Wraps the frame iterator (a progress bar).

    Returns
    -------
    dict
        The hypotheses artefact (docs/ARCHITECTURE.md): arrays of length N ``frame``, ``u``, ``v``
        (ground anchor, original pixels), ``scale``, ``height_px`` (original pixels), ``view``,
        ``view_angle`` (rad), ``key``, ``score`` (1 / max(d, 0.5)), ``distance`` (d, pixels of the
        resized frames), ``alpha (N, m)``, ``template``; ``n_frames``, ``key_names``.
    """
    T = len(frames)
    m = bank.alpha.shape[1] if bank.alpha.ndim == 2 else 0
    if T == 0 or len(bank) == 0:
        return empty_hypotheses(T, bank.key_names, m)
    nb = bank.n_bins
    if bank.points.n_channels != 3 * nb:
        raise ValueError("detect: the bank's channels are not 3 slots × n_bins; rebuild it")

    pad = padding_for(bank.points, cfg.stride)

    def prep(i):
        f = frames[i]
        if cfg.resize != 1.0:
            f = cv2.resize(f, None, fx=cfg.resize, fy=cfg.resize, interpolation=cv2.INTER_AREA)
        return prepare_frame(frame_distances(f, nb, cfg), pad, cfg.tau, cfg.stride)

    cache: dict[int, np.ndarray] = {}
    group = bank.key * len(bank.view_angles) + bank.view
    out = {k: [] for k in ("frame", "x", "y", "template", "distance")}
    it = range(T) if progress is None else progress(range(T))
    for t in it:
        for i in (t - 1, t, t + 1):
            j = min(max(i, 0), T - 1)
            if j not in cache:
                cache[j] = prep(j)
        for old in [k for k in cache if k < t - 1]:
            del cache[old]
        slots = [cache[max(t - 1, 0)], cache[t], cache[min(t + 1, T - 1)]]
        mt = match_frames(slots, bank.points, cfg.tau, cfg.per_template, cfg.max_candidates)
        ok = mt.distance < cfg.max_distance
        tid, x, y, d = mt.template[ok], mt.x[ok], mt.y[ok], mt.distance[ok]
        keep = spatial_nms(x, y, -d, cfg.nms_radius * bank.height_px[tid], group[tid],
                           max_keep=cfg.per_frame)
        out["frame"].append(np.full(len(keep), t))
        for k, a in (("x", x), ("y", y), ("template", tid), ("distance", d)):
            out[k].append(a[keep])
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}
    frame = cat["frame"].astype(np.int64)
    tid = cat["template"].astype(np.int64)
    d = cat["distance"].astype(float)
    x, y = cat["x"].astype(float), cat["y"].astype(float)
    if cfg.temporal_window > 0 and len(d):
        keep = temporal_nms(frame, x, y, -d, cfg.temporal_window,
                            cfg.nms_radius * bank.height_px[tid], group[tid])
        frame, tid, d, x, y = frame[keep], tid[keep], d[keep], x[keep], y[keep]
    # top_k per frame
    order = np.lexsort((d, frame))
    frame, tid, d, x, y = frame[order], tid[order], d[order], x[order], y[order]
    rank = np.arange(len(frame)) - np.searchsorted(frame, frame, side="left")
    sel = rank < cfg.top_k
    frame, tid, d, x, y = frame[sel], tid[sel], d[sel], x[sel], y[sel]
    inv = 1.0 / cfg.resize
    return {
        "frame": frame, "u": (x + 0.5) * inv - 0.5, "v": (y + 0.5) * inv - 0.5, "scale": bank.scale[tid].astype(np.int64),
        "height_px": bank.height_px[tid] * inv, "view": bank.view[tid].astype(np.int64),
        "view_angle": bank.view_angle[tid].astype(float), "key": bank.key[tid].astype(np.int64),
        "score": 1.0 / np.maximum(d, 0.5), "distance": d, "alpha": bank.alpha[tid].astype(float),
        "template": tid, "n_frames": int(T), "key_names": np.array(bank.key_names, dtype=str),
    }
