"""The key-pose detector: oriented chamfer matching of a template bank over a video.

For every frame t: Canny edges and orientations, one truncated distance transform per orientation
bin (computed once per frame and reused for the three slots t−1, t, t+1 of its neighbours); coarse-
to-fine matching of every template (:func:`.chamfer.match_stack`); spatial non-maximum suppression
within each (key posture, view) group; then, over the whole video, temporal non-maximum suppression
(a key posture is an instant: keep the best of each group within ±``temporal_window`` frames) and the
``top_k`` best per frame. Frames may be resized first (``resize``) so that people fit the bank's
scales; positions are reported in the original pixels.

**Within the person track** (``boxes`` given: the ``persons`` artefact's boxes, NaN where the person is
not found): each frame is searched only for ground anchors near its box (``track_margin_u`` of the box
width either side, ``track_margin_v`` of its height around the box bottom: the region
``filter/person_track`` keeps) and only with the templates whose silhouette height is
``track_height_lo``–``track_height_hi`` times the box height (the scale the box implies). Frames without
a box (beyond ``track_hold`` frames of one) are not searched. The distance images are still those of the
whole frame, so a match inside the region scores exactly as it would in a whole-frame search.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable, Iterable

from keypose_flow.lazy import cv2
import numpy as np

from .anchor import refine_anchors
from .chamfer import FramePlanes, coarse_groups, match_frames, padding_for, prepare_frame
from .distance import oriented_distance_transforms
from .edges import oriented_edges
from .nms import spatial_nms, temporal_nms
from ..params import param
from .templates import TemplateBank
from .weights import scene_background_rates

__all__ = ["DetectorConfig", "frame_distances", "detect", "detect_keys", "empty_hypotheses", "search_regions",
           "window_planes"]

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
    track_margin_u, track_margin_v : float
        With a person track: the searched ground anchors lie within ``track_margin_u`` of the box width
        left and right of the box and within ``track_margin_v`` of its height above and below its bottom.
    track_height_lo, track_height_hi : float
        With a person track: templates whose silhouette height (pixels) is within these multiples of the
        box height are matched (the nearest scale when none is).
    track_height_hi_front : float
        With a person track and > 0: the upper multiple for the front and back views' templates (view
        within 22.5° of 0° or 180°) instead of ``track_height_hi``.
    track_hold : int
        With a person track: a frame without a box is searched around the nearest box at most this many
        frames away; farther frames are not searched.
    coarse : {"grouped", "per_template"}
        Coarse pass: one per (key, view, scale) group of training samples, each sample scored with
        its own coarse points at the group's minima (:func:`.chamfer.coarse_groups`; about a third of
        the work for three samples; synthetic recall unchanged with the learned weights, but on the
        real golf clip the finish peaks 6 frames before its hand-marked hold), or one per template
        (the default).
    anchor_refine : {"off", "on", "activity"}
        Refine each kept hypothesis's scale and ground anchor on the frame's distance images
        (:mod:`.anchor`): the bank's 10 % scale steps leave the anchor of a template smaller than the
        person above her feet. "activity": on for walking banks, off otherwise. Default "off": on the
        stress world it removes most of the retained detections' depth bias but over-scales some
        back views and moves the linker's and the chain choice's decisions (docs/detect.md).
    anchor_gamma : float
        γ of the refinement's scale normalisation ``d · r^(−γ)`` (a larger template's spread-out points
        have larger distances for the same relative misfit; the detection itself ranks with
        ``scale_exponent``).
    anchor_r_min, anchor_r_max : float
        Bounds of the refined scale relative to the matched template's.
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
    track_margin_u: float = param(0.5, "person track: anchor slack left/right of the box, fraction of its width",
                                  low=0)
    track_margin_v: float = param(0.3, "person track: anchor slack around the box bottom, fraction of its height",
                                  low=0)
    track_height_lo: float = param(0.8, "person track: smallest template silhouette height / box height",
                                   low=0, low_open=True)
    track_height_hi: float = param(1.45, "person track: largest template silhouette height / box height",
                                   low=0, low_open=True)
    track_height_hi_front: float = param(0.0, "person track: largest template silhouette height / box height "
                                              "for the front and back views (within 22.5 deg of facing the camera "
                                              "or away; HOG's box is 1.04-1.11 of a toward / away walker's height "
                                              "against 0.70-0.95 seen from the side, so a front template of "
                                              "track_height_hi x her box is 1.5x her height: stress w29); 0: "
                                              "track_height_hi for every view", low=0)
    track_hold: int = param(10, "person track: frames a box is held into a run without one", low=0)
    anchor_refine: str = param("off", "refine each hypothesis's scale and ground anchor continuously "
                               "(detect/anchor.py): 'on', 'off', or 'activity' (walking banks on, golf off); "
                               "off by default: measured on the stress world, not yet a net gain "
                               "(docs/detect.md)", choices=("activity", "on", "off"))
    anchor_gamma: float = param(0.25, "anchor refinement: γ of its scale normalisation d·r^(−γ) (chosen on "
                                      "the stress world's train scenes, docs/detect.md)", low=0)
    anchor_r_min: float = param(0.8, "anchor refinement: smallest scale relative to the matched template",
                                low=0, low_open=True)
    anchor_r_max: float = param(1.35, "anchor refinement: largest scale relative to the matched template",
                                low=0, low_open=True)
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
           progress: Callable[[Iterable], Iterable] | None = None, boxes: np.ndarray | None = None) -> dict:
    """Detect key postures in a video.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR (or a sequence of such frames)
    bank : TemplateBank
    cfg : DetectorConfig
    progress : callable, optional
        Wraps the frame iterator (a progress bar).
    boxes : ndarray of shape (T, 4), optional
        The person's box (u0, v0, u1, v1) per frame in the pixels of ``frames``, NaN where she is not
        found: search only near it, at its scale (module docstring). None, or no finite box at all: the
        whole frame, every scale.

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
    regions = None
    if boxes is not None:
        boxes = np.asarray(boxes, float)
        if boxes.shape != (T, 4):
            raise ValueError(f"detect: boxes must be (T, 4) = ({T}, 4) person boxes, got {boxes.shape}; pass "
                             "the persons artefact's boxes_scene of the same scene")
        if np.isfinite(boxes).all(axis=1).any():
            regions = search_regions(boxes, bank, cfg, frames[0].shape[:2])
    if regions is not None:     # within the person track: a few windows per frame
        from .parallel import match_regions_chunked  # speed (#18): frames split over the cores, same output
        cat = match_regions_chunked(frames, bank, cfg, norm, group, progress, regions)
    else:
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
    r = np.ones(len(frame))
    if anchor_refine_on(cfg, bank) and len(frame):
        def dist(i):
            f = frames[i]
            if cfg.resize != 1.0:
                f = cv2.resize(f, None, fx=cfg.resize, fy=cfg.resize, interpolation=cv2.INTER_AREA)
            return frame_distances(f, bank.n_bins, cfg)
        x, y, r = refine_anchors(dist, T, bank.points, frame, tid, x, y, cfg.tau, cfg.anchor_gamma,
                                 cfg.anchor_r_min, cfg.anchor_r_max)
    inv = 1.0 / cfg.resize
    return {
        "frame": frame, "u": (x + 0.5) * inv - 0.5, "v": (y + 0.5) * inv - 0.5, "scale": bank.scale[tid].astype(np.int64),
        "height_px": bank.height_px[tid] * r * inv, "view": bank.view[tid].astype(np.int64),
        "view_angle": bank.view_angle[tid].astype(float), "key": bank.key[tid].astype(np.int64),
        "score": 1.0 / np.maximum(dn, 0.5), "distance": d, "alpha": bank.alpha[tid].astype(float),
        "template": tid, "n_frames": int(T), "key_names": np.array(bank.key_names, dtype=str),
    }


def anchor_refine_on(cfg: DetectorConfig, bank: TemplateBank) -> bool:
    """Whether :func:`detect` refines the anchors (``cfg.anchor_refine``; "activity": walking banks)."""
    if cfg.anchor_refine not in ("activity", "on", "off"):
        raise ValueError(f"detect: anchor_refine must be 'activity', 'on' or 'off', got {cfg.anchor_refine!r}")
    return cfg.anchor_refine == "on" or (cfg.anchor_refine == "activity" and bank.activity == "walking")


def search_regions(boxes: np.ndarray, bank: TemplateBank, cfg: DetectorConfig, image_shape: tuple[int, int]
                   ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Where and with which templates each frame is searched, given the person's boxes.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        Person boxes (u0, v0, u1, v1) in pixels of the frames before ``cfg.resize``; NaN: not found.
    bank : TemplateBank
    cfg : DetectorConfig
    image_shape : (H, W)
        Size of the frames before ``cfg.resize``.

    Returns
    -------
    windows : ndarray of shape (T, 4) int
        Anchor window (x0, y0, x1, y1) in resized pixels, x1/y1 exclusive, x0/y0 multiples of the
        stride; (0, 0, 0, 0) where the frame is not searched.
    templates : list of T ndarray of int
        Templates matched in each frame (empty where not searched).
    """
    from ..persons.filter import hold_boxes  # the same hold as filter/person_track

    s = float(cfg.resize)
    H, W = int(round(image_shape[0] * s)), int(round(image_shape[1] * s))
    b = s * (hold_boxes(boxes, cfg.track_hold) + 0.5) - 0.5
    T = len(b)
    sil = (bank.bbox[:, 3] - bank.bbox[:, 1]).astype(float)
    scales = np.unique(bank.scale)
    sil_scale = np.array([np.median(sil[bank.scale == k]) for k in scales])
    scale_index = np.searchsorted(scales, bank.scale)
    # front or back view: within half a bin of eight (22.5 deg) of facing the camera or away from it
    frontal = np.abs(np.cos(np.asarray(bank.view_angle, float))) >= np.cos(np.radians(22.5)) - 1e-9
    windows = np.zeros((T, 4), np.int64)
    templates: list[np.ndarray] = []
    st = int(cfg.stride)
    for t in range(T):
        u0, v0, u1, v1 = b[t]
        w, h = u1 - u0, v1 - v0
        if not (np.isfinite(b[t]).all() and w > 0 and h > 0):
            templates.append(np.zeros(0, np.int64))
            continue
        x0 = max(int(np.floor(u0 - cfg.track_margin_u * w)), 0)
        x1 = min(int(np.ceil(u1 + cfg.track_margin_u * w)) + 1, W)
        y0 = max(int(np.floor(v1 - cfg.track_margin_v * h)), 0)
        y1 = min(int(np.ceil(v1 + cfg.track_margin_v * h)) + 1, H)
        x0, y0 = x0 - x0 % st, y0 - y0 % st
        if x1 <= x0 or y1 <= y0:
            templates.append(np.zeros(0, np.int64))
            continue
        r = sil_scale / h
        ok = (r >= cfg.track_height_lo) & (r <= cfg.track_height_hi)
        if not ok.any():  # the person is outside the bank's range: its nearest scale
            gap = np.maximum(np.log(cfg.track_height_lo / r), np.log(r / cfg.track_height_hi))
            ok = gap == gap.min()
        windows[t] = (x0, y0, x1, y1)
        use = np.isin(bank.scale, scales[ok])
        if cfg.track_height_hi_front > 0:
            # a front / back template taller than track_height_hi_front x the box: not her (HOG's box
            # already spans a toward walker's whole height); the scale's own median decides the others
            tall = frontal & (sil_scale[scale_index] / h > cfg.track_height_hi_front)
            if (use & ~tall).any():
                use &= ~tall
        templates.append(np.flatnonzero(use))
    return windows, templates


def window_planes(D: np.ndarray, window: tuple[int, int, int, int], padding: tuple[int, int, int, int],
                  tau: float, stride: int) -> FramePlanes:
    """:func:`~.chamfer.prepare_frame` of an anchor window of a frame's distance images.

    The window's anchors look their template points up in the frame's own distance images (``tau``
    outside the frame only), so every match inside the window scores exactly as in the whole frame;
    the whole frame as window gives :func:`~.chamfer.prepare_frame`'s planes.

    Parameters
    ----------
    D : ndarray of shape (n_bins, H, W)
        The whole frame's truncated oriented distance images, pixels.
    window : (x0, y0, x1, y1)
        Anchor window, pixels (x1, y1 exclusive).
    padding : from :func:`~.chamfer.padding_for`
    tau : float
    stride : int

    Returns
    -------
    FramePlanes
        Anchor (0, 0) of the planes is pixel (x0, y0) of the frame.
    """
    return prepare_frame(D, padding, tau, stride, window=window)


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


def _match_regions(frames, bank: TemplateBank, cfg: DetectorConfig, norm: np.ndarray, group: np.ndarray,
                   progress, regions) -> dict[str, np.ndarray]:
    """:func:`_match_video` within the person's windows, with each frame's templates."""
    windows, tsets = regions
    T = len(frames)
    nb = bank.n_bins
    if cfg.coarse not in ("grouped", "per_template"):
        raise ValueError(f"detect: coarse must be 'grouped' or 'per_template', got {cfg.coarse!r}")
    subs: dict[tuple, tuple] = {}       # template set -> (sub-bank points, padding, coarse groups)

    def sub_bank(ids: np.ndarray):
        key = tuple(ids.tolist())
        if key not in subs:
            sb = bank.subset(ids)
            shared = (coarse_groups(sb.points, (sb.key * len(sb.view_angles) + sb.view)
                                    * (int(sb.scale.max()) + 1) + sb.scale)
                      if cfg.coarse == "grouped" else None)
            subs[key] = (sb.points, padding_for(sb.points, cfg.stride), shared)
        return subs[key]

    def dist(i):
        f = frames[i]
        if cfg.resize != 1.0:
            f = cv2.resize(f, None, fx=cfg.resize, fy=cfg.resize, interpolation=cv2.INTER_AREA)
        return frame_distances(f, nb, cfg)

    cache: dict[int, np.ndarray] = {}
    out = {k: [] for k in ("frame", "x", "y", "template", "distance")}
    it = range(T) if progress is None else progress(range(T))
    for t in it:
        ids = tsets[t]
        if len(ids) == 0:
            continue
        for i in (t - 1, t, t + 1):
            j = min(max(i, 0), T - 1)
            if j not in cache:
                cache[j] = dist(j)
        for old in [k for k in cache if k < t - 1]:
            del cache[old]
        points, pad, shared = sub_bank(ids)
        win = windows[t]
        slots = [window_planes(cache[j], win, pad, cfg.tau, cfg.stride)
                 for j in (max(t - 1, 0), t, min(t + 1, T - 1))]
        mt = match_frames(slots, points, cfg.tau, cfg.per_template, cfg.max_candidates, groups=shared)
        ok = mt.distance < cfg.max_distance
        tid = ids[mt.template[ok]]
        x, y, d = mt.x[ok] + win[0], mt.y[ok] + win[1], mt.distance[ok]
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
                progress: Callable[[Iterable], Iterable] | None = None, boxes: np.ndarray | None = None
                ) -> dict:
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
    boxes : ndarray of shape (T, 4), optional
        The person's boxes (pixels of ``frames``, NaN where not found): search near them only
        (:func:`detect`).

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
    hyp = detect(frames, bank, cfg, progress=progress, boxes=boxes)
    hyp["template"] = original[hyp["template"]]  # indices into the whole bank
    hyp["weights"] = bank.weights
    hyp["key_heading_offset"] = key_offsets
    return hyp
