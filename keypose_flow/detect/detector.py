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

from .chamfer import coarse_groups, match_frames, padding_for, prepare_frame
from .distance import oriented_distance_transforms
from .edges import oriented_edges
from .nms import spatial_nms, temporal_nms
from ..params import param
from .templates import TemplateBank
from .weights import scene_background_rates

__all__ = ["DetectorConfig", "frame_distances", "detect", "detect_keys", "empty_hypotheses"]

log = logging.getLogger(__name__)


@dataclass
class DetectorConfig:
    """Parameters of :func:`detect`: the ``detector/chamfer`` stage's (the stage adds ``keys`` and
    ``weights``; the one-stage ``detector/*_chamfer`` stages take these and :class:`BankConfig`'s).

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
    per_location : int
        At most this many of a frame's ``top_k`` lie within ``nms_radius`` of one another
        (0: no limit), so that one place (a person-like distractor) cannot fill the list.
    max_distance : float
        Hypotheses at or above this distance (pixels) are dropped.
    resize : float
        Scale applied to the frames before detection (1 = none).
    scale_exponent : float
        γ of the scale normalisation: hypotheses are ranked, suppressed and scored by
        ``d · (h_min / h)^γ`` with h the template height (0: raw distances).
    scene_background : bool
        Re-weight the contour points against this video's own background: the bank's foreground
        hit rates against background hit rates measured at random anchors of
        ``n_background_frames`` frames (:func:`.weights.scene_background_rates`).
    n_background_frames : int
    seed : int
        Seed of the random anchors.
    coarse : {"grouped", "per_template"}
        Coarse pass: one per (key, view, scale) group of training samples, each sample scored with
        its own coarse points at the group's minima (:func:`.chamfer.coarse_groups`; about a third of
        the work for three samples; synthetic recall unchanged with the learned weights, but on the
        real golf clip the finish peaks 6 frames before its hand-marked hold), or one per template
        (the default).
    """

    tau: float = param(12.0, "distance truncation, pixels", low=0, low_open=True)
    bin_penalty: float = param(3.0, "cost of a neighbouring orientation bin, pixels", low=0)
    canny_low: float = param(20.0, "Canny low threshold (grey levels per pixel, Sobel L1)", low=0)
    canny_high: float = param(50.0, "Canny high threshold", low=0)
    blur_sigma: float = param(1.0, "Gaussian smoothing before Canny, pixels", low=0)
    min_edge_length: int = param(0, "edge fragments shorter than this are dropped, pixels", low=0)
    stride: int = param(4, "coarse anchor stride, pixels (1: exhaustive)", low=1)
    per_template: int = param(2, "coarse minima refined per template and frame", low=1)
    max_candidates: int = param(400, "candidates refined per frame", low=1)
    nms_radius: float = param(0.3, "spatial suppression radius, fraction of the template height", low=0)
    per_frame: int = param(30, "hypotheses kept per frame after spatial suppression", low=1)
    temporal_window: int = param(3, "temporal suppression half-width, frames (0: off)", low=0)
    top_k: int = param(5, "hypotheses kept per frame", low=1)
    per_location: int = param(2, "at most this many of a frame's top_k around one place (0: no cap)", low=0)
    max_distance: float = param(8.0, "hypotheses at or above this chamfer distance are dropped, px", low=0,
                                low_open=True)
    resize: float = param(1.0, "scale applied to the frames first (people should be 60–120 px)", low=0,
                          low_open=True)
    scale_exponent: float = param(0.5, "rank by d·(h_min/h)^γ: γ, the scale normalisation (0: raw d)")
    scene_background: bool = param(False, "re-weight contour points against this video's own background "
                                          "(bank foreground rates vs. random anchors)")
    n_background_frames: int = param(8, "frames sampled for scene_background", low=1)
    seed: int = param(0, "seed of the scene_background anchors (the one-stage detector/*_chamfer stages seed "
                         "the template bank's random choices with it too)")
    coarse: str = param("per_template", "coarse pass: per template, or per (key, view, scale) group of "
                        "samples ('grouped': 2x faster, recall measured in benchmarks/detect.py)",
                        choices=("per_template", "grouped"))


def frame_distances(frame: np.ndarray, n_bins: int, cfg: DetectorConfig) -> np.ndarray:
    """Oriented truncated distance transforms of one frame, (n_bins, H, W) float32 pixels."""
    e, b = oriented_edges(frame, n_bins, cfg.canny_low, cfg.canny_high, cfg.blur_sigma,
                          cfg.min_edge_length)
    return oriented_distance_transforms(e, b, n_bins, cfg.tau, cfg.bin_penalty)


def scene_weighted(frames: np.ndarray, bank: TemplateBank, cfg: DetectorConfig) -> TemplateBank:
    """The bank re-weighted against the background of ``frames`` (see ``scene_background``)."""
    T = len(frames)
    ids = np.unique(np.linspace(0, T - 1, min(cfg.n_background_frames, T)).round().astype(int))
    stacks = []
    for i in ids:
        f = frames[i]
        if cfg.resize != 1.0:
            f = cv2.resize(f, None, fx=cfg.resize, fy=cfg.resize, interpolation=cv2.INTER_AREA)
        stacks.append(frame_distances(f, bank.n_bins, cfg))
    p = bank.points
    p_bg = scene_background_rates(stacks, p.dx, p.dy, p.channel, bank.n_bins, cfg.tau,
                                  np.random.default_rng(cfg.seed))
    pf = np.clip(bank.p_fg.astype(float), 1e-3, 1 - 1e-3)
    llr = np.log(pf * (1.0 - p_bg)) - np.log(p_bg * (1.0 - pf))
    top = np.maximum.reduceat(llr, p.start[:-1])
    top = np.repeat(np.where(top > 0, top, 1.0), np.diff(p.start))
    return bank.with_point_weights(np.maximum(llr, 0.1 * top), "scene")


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
        ``view_angle`` (rad), ``key``, ``score`` (1 / max(d · (h_min / h)^γ, 0.5)), ``distance``
        (d, pixels of the resized frames), ``alpha (N, m)``, ``template``; ``n_frames``, ``key_names``.
    """
    T = len(frames)
    m = bank.alpha.shape[1] if bank.alpha.ndim == 2 else 0
    if T == 0 or len(bank) == 0:
        return empty_hypotheses(T, bank.key_names, m)
    if bank.points.n_channels != 3 * bank.n_bins:
        raise ValueError("detect: the bank's channels are not 3 slots × n_bins; rebuild it")

    if cfg.scene_background:
        bank = scene_weighted(frames, bank, cfg)
    group = bank.key * len(bank.view_angles) + bank.view
    # distances of larger templates are larger for the same relative misfit: rank by
    # d · (h_min / h)^γ (γ = scale_exponent; measured on the synthetic scenes, docs/detect.md)
    norm = (bank.height_px.min() / bank.height_px) ** cfg.scale_exponent
    from .parallel import match_video_chunked  # speed (#18): frames split over the cores, same output
    cat = match_video_chunked(frames, bank, cfg, norm, group, progress)
    frame = cat["frame"].astype(np.int64)
    tid = cat["template"].astype(np.int64)
    d = cat["distance"].astype(float)
    x, y = cat["x"].astype(float), cat["y"].astype(float)
    dn = d * norm[tid]
    if cfg.temporal_window > 0 and len(d):
        keep = temporal_nms(frame, x, y, -dn, cfg.temporal_window,
                            cfg.nms_radius * bank.height_px[tid], group[tid])
        frame, tid, d, dn, x, y = frame[keep], tid[keep], d[keep], dn[keep], x[keep], y[keep]
    order = np.lexsort((dn, frame))
    frame, tid, d, dn, x, y = (a[order] for a in (frame, tid, d, dn, x, y))
    sel = _top_per_frame(frame, x, y, cfg.nms_radius * bank.height_px[tid], cfg)
    frame, tid, d, dn, x, y = (a[sel] for a in (frame, tid, d, dn, x, y))
    inv = 1.0 / cfg.resize
    return {
        "frame": frame, "u": (x + 0.5) * inv - 0.5, "v": (y + 0.5) * inv - 0.5, "scale": bank.scale[tid].astype(np.int64),
        "height_px": bank.height_px[tid] * inv, "view": bank.view[tid].astype(np.int64),
        "view_angle": bank.view_angle[tid].astype(float), "key": bank.key[tid].astype(np.int64),
        "score": 1.0 / np.maximum(dn, 0.5), "distance": d, "alpha": bank.alpha[tid].astype(float),
        "template": tid, "n_frames": int(T), "key_names": np.array(bank.key_names, dtype=str),
    }


def _match_video(frames, bank: TemplateBank, cfg: DetectorConfig, norm: np.ndarray, group: np.ndarray,
                 progress=None, ts: range | None = None) -> dict[str, np.ndarray]:
    """Chamfer matches of every frame (slots t−1, t, t+1) after spatial suppression, concatenated:
    ``frame``, ``x``, ``y`` (resized pixels), ``template``, ``distance``."""
    T = len(frames)
    nb = bank.n_bins
    pad = padding_for(bank.points, cfg.stride)

    def prep(i):
        f = frames[i]
        if cfg.resize != 1.0:
            f = cv2.resize(f, None, fx=cfg.resize, fy=cfg.resize, interpolation=cv2.INTER_AREA)
        return prepare_frame(frame_distances(f, nb, cfg), pad, cfg.tau, cfg.stride)

    if cfg.coarse not in ("grouped", "per_template"):
        raise ValueError(f"detect: coarse must be 'grouped' or 'per_template', got {cfg.coarse!r}")
    shared = (coarse_groups(bank.points, (bank.key * len(bank.view_angles) + bank.view)
                            * (int(bank.scale.max()) + 1) + bank.scale)
              if cfg.coarse == "grouped" else None)
    cache: dict[int, np.ndarray] = {}
    out = {k: [] for k in ("frame", "x", "y", "template", "distance")}
    ts = range(T) if ts is None else ts  # the frames matched (others are context)
    it = ts if progress is None else progress(ts)
    for t in it:
        for i in (t - 1, t, t + 1):
            j = min(max(i, 0), T - 1)
            if j not in cache:
                cache[j] = prep(j)
        for old in [k for k in cache if k < t - 1]:
            del cache[old]
        slots = [cache[max(t - 1, 0)], cache[t], cache[min(t + 1, T - 1)]]
        mt = match_frames(slots, bank.points, cfg.tau, cfg.per_template, cfg.max_candidates,
                          groups=shared)
        ok = mt.distance < cfg.max_distance
        tid, x, y, d = mt.template[ok], mt.x[ok], mt.y[ok], mt.distance[ok]
        keep = spatial_nms(x, y, -d * norm[tid], cfg.nms_radius * bank.height_px[tid],
                           group[tid], max_keep=cfg.per_frame)
        out["frame"].append(np.full(len(keep), t))
        for k, a in (("x", x), ("y", y), ("template", tid), ("distance", d)):
            out[k].append(a[keep])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


def _top_per_frame(frame: np.ndarray, x: np.ndarray, y: np.ndarray, radius: np.ndarray, cfg: DetectorConfig
                   ) -> np.ndarray:
    """Mask of the ``top_k`` best of each frame, at most ``per_location`` of them within ``radius`` of
    one another; the hypotheses are sorted by frame, best first."""
    if not (cfg.per_location > 0 and len(frame)):
        rank = np.arange(len(frame)) - np.searchsorted(frame, frame, side="left")
        return rank < cfg.top_k
    sel = np.zeros(len(frame), bool)
    bounds = np.flatnonzero(np.diff(frame)) + 1
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, len(frame)]):  # over frames
        crowd = np.zeros(hi - lo, np.int64)
        taken = 0
        for i in range(lo, hi):  # over the frame's hypotheses, best first
            near = np.hypot(x[lo:hi] - x[i], y[lo:hi] - y[i]) <= radius[i]
            if crowd[i - lo] >= cfg.per_location:
                continue
            sel[i] = True
            crowd[near] += 1
            taken += 1
            if taken >= cfg.top_k:
                break
    return sel


def detect_keys(frames: np.ndarray, bank: TemplateBank, cfg: DetectorConfig = DetectorConfig(),
                keys: Iterable[str] = (), weights: str = "template",
                progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """:func:`detect` with some of the bank's key postures and its learned or uniform weights.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
    bank : TemplateBank
    cfg : DetectorConfig
    keys : iterable of str
        Key postures to detect (empty: all of the bank's).
    weights : {"template", "uniform"}
        The bank's contour weights or uniform ones.

    Returns
    -------
    dict
        The hypotheses artefact with ``template`` indexing the whole bank, plus ``weights`` (the bank's
        weights name) and ``key_heading_offset (K,)`` (:meth:`TemplateBank.key_heading_offsets`).

    Raises
    ------
    ValueError
        For a key the bank does not have.
    """
    keys = list(keys)
    original = np.arange(len(bank))
    key_offsets = bank.key_heading_offsets()
    if keys:
        unknown = [k for k in keys if k not in bank.key_names]
        if unknown:
            raise ValueError(f"detector: unknown keys {unknown}; the bank has {list(bank.key_names)}")
        ids = [bank.key_names.index(k) for k in keys]
        original = np.flatnonzero(np.isin(bank.key, ids))
        bank = bank.subset(original)
    bank = bank.with_weights("uniform" if weights == "uniform" else "template")
    hyp = detect(frames, bank, cfg, progress=progress)
    hyp["template"] = original[hyp["template"]]  # indices into the whole bank
    hyp["weights"] = bank.weights
    hyp["key_heading_offset"] = key_offsets
    return hyp
