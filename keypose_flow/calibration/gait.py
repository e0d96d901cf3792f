"""A gait prior on the metric scale of a walk: step length ≈ k × stature, the cadence measured.

Where the vanishing geometry leaves the focal length open (a static camera with a walk along the line
of sight: the focal length only scales her depth; a long lens on a camera that does not turn), her walk
still says how far she goes: she takes a step every ``P`` frames (the period of her box's width and
height, :func:`step_period`) and a step is about ``k`` × her stature long. A camera estimate puts her
feet on the ground (:func:`step_length`); with a wrong focal length the distance she covers per step is
wrong in proportion (along the line of sight) or hardly at all (across it). ``estimate_camera`` adds the
disagreement, ``log(step / (k stature)) / sigma``, to its residuals (``EstimateConfig.gait_period``),
beside a weak prior on the focal length (the assumed one, x/÷ 1.65): the fit moves whichever of focal
length, horizon and camera height the boxes leave free, and the covariance says how well the three
are then known.

``k`` and its spread are fitted on the CMU **train** walking trials (``splits.yaml``; step length =
root speed × step period, the period from the alternation of the feet along the walking direction,
stature = :meth:`keypose_flow.mocap.skeleton.Skeleton.height`): 07_01 0.485, 07_02 0.474, 07_05 0.502,
07_09 0.517, 07_10 0.544, 07_11 0.585, 16_15 0.409, 35_01 0.438 → mean 0.494, standard deviation of the
log 0.115 (``/work/video-cache/exp/gait_k.py`` of 2026-12-18f; docs/calibration.md). The published
rule for adults, step length ≈ 0.41–0.45 × stature at a comfortable speed, is within 1 sigma. A step
over stature divided by the cadence (the "walk ratio", Sekiya & Nagasaki 1998) spreads more on the same
trials (0.159 in log) and is not used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["STEP_PER_STATURE", "STEP_LOG_SIGMA", "GaitMeasure", "step_period", "step_length",
           "step_from_ground", "ground_points"]

#: mean step length / stature of the CMU train walking trials (8 trials, 0.41-0.59)
STEP_PER_STATURE = 0.494
#: standard deviation of log(step length / stature) over the same trials
STEP_LOG_SIGMA = 0.115
#: stride periods searched, seconds (cadence 67-150 steps a minute; the train trials: 1.02-1.56 s)
STRIDE_SECONDS = (0.9, 1.8)
#: smallest prominence of the legs' self-similarity at the stride for a measured cadence
MIN_PERIODICITY = 0.08
#: window of the per-pixel moving average taken off the leg crops, seconds (over a stride: 0.9 s moved
#: the stride peaks of walks along the line of sight to 0.8x, 2 s left them +5-20 %; stress scenes)
DETREND_SECONDS = 2.0


@dataclass
class GaitMeasure:
    """The cadence read from a person's boxes.

    Attributes
    ----------
    period : float
        Frames per step (NaN when not measured).
    strength : float
        Normalised autocorrelation of the detrended box width and height at ``period`` (0-1).
    frames : int
        Frames with a box.
    success : bool
        ``strength`` >= :data:`MIN_PERIODICITY` and enough frames for two strides.
    message : str
    """

    period: float
    strength: float
    frames: int
    success: bool
    message: str


def _leg_crops(frames: np.ndarray, boxes: np.ndarray, size: tuple[int, int] = (24, 40)) -> np.ndarray:
    """Her legs in every frame: the box's lower 55 % (1.5 x its width across), grey, resampled to
    ``size`` (w, h) and standardised; rows of NaN without a box. Shape (T, w h)."""
    import cv2

    T = len(frames)
    out = np.full((T, size[0] * size[1]), np.nan, np.float32)
    for t in range(T):
        b = boxes[t]
        if not (np.isfinite(b).all() and b[2] > b[0] and b[3] > b[1]):
            continue
        u0, v0, u1, v1 = (float(x) for x in b)
        y0, y1 = v0 + 0.45 * (v1 - v0), v1
        xc, w = 0.5 * (u0 + u1), 1.5 * (u1 - u0)
        sx, sy = size[0] / w, size[1] / (y1 - y0)
        M = np.array([[sx, 0.0, -(xc - 0.5 * w) * sx], [0.0, sy, -y0 * sy]])
        img = frames[t]
        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        c = cv2.warpAffine(g.astype(np.float32), M, size, flags=cv2.INTER_AREA,
                           borderMode=cv2.BORDER_REPLICATE).ravel()
        sd = float(c.std())
        if sd > 1e-3:
            out[t] = (c - c.mean()) / sd
    return out


def step_period(frames: np.ndarray, boxes: np.ndarray, fps: float) -> GaitMeasure:
    """Frames per step from the self-similarity of her legs over time (Cutler & Davis, "Robust
    real-time periodic motion detection, analysis, and applications", PAMI 2000).

    The lower 55 % of her box (:func:`_leg_crops`), each pixel less its moving average over
    :data:`DETREND_SECONDS`, is compared with itself ``L`` frames later (mean correlation of the
    standardised crops, every pair of frames with a box); a gait repeats after one stride (two steps). The person tracker's boxes do not follow the gait (their width is a fixed
    fraction of the detector's window), the image inside them does. The stride is the first peak at lags
    of :data:`STRIDE_SECONDS` at least 0.6 x as prominent as the most prominent one (prominence: the peak
    over the lowest correlation between half its lag and it), refined by a parabola; the step period is half of it. At a step's lag the two legs
    have swapped, which looks alike only from the side, so the stride is searched, not the step.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) or (T, H, W)
        uint8 frames.
    boxes : ndarray of shape (T, 4)
        ``(u0, v0, u1, v1)`` pixels of ``frames``; NaN rows where she is not found.
    fps : float
        Frames per second.

    Returns
    -------
    GaitMeasure
        ``success`` False (a value, with a message) when the clip is shorter than two strides or shows
        no periodicity of at least :data:`MIN_PERIODICITY`.
    """
    b = np.asarray(boxes, float)
    if b.ndim != 2 or b.shape[1] != 4 or len(b) != len(frames):
        raise ValueError(f"step_period: boxes must be (T, 4) with T = {len(frames)} frames, got {b.shape}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"step_period: fps must be positive, got {fps}")
    X = _leg_crops(frames, b)
    ok = np.isfinite(X).all(axis=1)
    n = int(ok.sum())
    T = len(X)
    # each pixel less its moving average over DETREND_SECONDS: what changes slowly (her size on a walk
    # along the line of sight, the background behind a moving camera) is not the gait; rows restandardised
    if n:
        k = np.ones(max(3, int(round(DETREND_SECONDS * fps))))
        X0 = np.where(ok[:, None], X, 0.0)
        num = np.apply_along_axis(lambda c: np.convolve(c, k, mode="same"), 0, X0)
        den = np.convolve(ok.astype(float), k, mode="same")[:, None]
        Y = X0 - num / np.maximum(den, 1.0)
        sd = Y.std(axis=1)
        ok &= sd > 1e-3
        X = np.where(ok[:, None], (Y - Y.mean(axis=1, keepdims=True)) / np.maximum(sd, 1e-3)[:, None], np.nan)
        n = int(ok.sum())
    lo, hi = int(np.floor(STRIDE_SECONDS[0] * fps)), int(np.ceil(STRIDE_SECONDS[1] * fps))
    hi = min(hi, int(0.6 * T))
    if n < 12 or hi <= lo + 2:
        return GaitMeasure(np.nan, 0.0, n, False, f"{n} frames with a box in a clip of {T}: too short for "
                           f"two strides of {STRIDE_SECONDS[0]}-{STRIDE_SECONDS[1]} s")
    X0 = np.where(ok[:, None], X, 0.0)
    D = X.shape[1]
    acf = np.full(hi + 2, np.nan)
    for L in range(1, hi + 2):
        m = ok[:T - L] & ok[L:]
        if m.sum() >= 5:
            acf[L] = float(np.einsum("ij,ij->", X0[:T - L][m], X0[L:][m])) / (m.sum() * D)
    peaks = []
    for L in range(lo, hi + 1):
        if np.isfinite(acf[L - 1:L + 2]).all() and acf[L] >= acf[L - 1] and acf[L] >= acf[L + 1]:
            base = np.nanmin(acf[max(1, L // 2):L])
            peaks.append((float(acf[L] - base), L))
    if not peaks:
        return GaitMeasure(np.nan, 0.0, n, False, "no periodicity of her legs at walking cadence")
    # the first peak nearly as prominent as the most prominent one: from the side, three steps (1.5
    # strides) look like one step and can make a taller peak than the stride
    top = max(p for p, _ in peaks)
    prom, best = min(((p, L) for p, L in peaks if p >= 0.6 * top), key=lambda x: x[1])
    y0, y1, y2 = acf[best - 1], acf[best], acf[best + 1]
    den = y0 - 2 * y1 + y2
    stride = float(best + (0.5 * (y0 - y2) / den if den < 0 else 0.0))
    period = 0.5 * stride
    good = prom >= MIN_PERIODICITY
    return GaitMeasure(period, prom, n, bool(good),
                       f"a stride every {stride / fps:.2f} s ({120 * fps / stride:.0f} steps a minute; "
                       f"periodicity {prom:.2f}{'' if good else f' < {MIN_PERIODICITY}: not used'})")


def step_from_ground(g: np.ndarray, period: float) -> float:
    """Metres per step of a ground track: averaged over one stride (``2 period`` frames: the front
    foot's swing cancels), the median over frames of the distance covered in one stride, / 2 (chords of
    a short arc: a curved walk is not shortened much).

    Parameters
    ----------
    g : ndarray of shape (T, 2)
        Her foot's ground position per frame, metres; NaN rows where unknown.
    period : float
        Frames per step.

    Returns
    -------
    float
        NaN when fewer than ``4 period`` frames are known (no two strides).
    """
    g = np.asarray(g, float)
    w = max(1, int(round(2 * period)))
    n = max(1, int(round(2 * period)))
    okg = np.isfinite(g).all(axis=1)
    if len(g) < n + w or int(okg.sum()) < n + w:
        return float("nan")
    k = np.ones(w)
    okf = okg.astype(float)
    den = np.convolve(okf, k, mode="valid")
    gz = np.where(okg[:, None], g, 0.0)
    sm = np.stack([np.convolve(gz[:, c], k, mode="valid") for c in range(2)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        sm = np.where((den >= 0.8 * w)[:, None], sm / den[:, None], np.nan)
    d = np.linalg.norm(sm[n:] - sm[:-n], axis=1)
    d = d[np.isfinite(d)]
    return float(np.median(d) * period / n) if len(d) else float("nan")


def ground_points(H_ground: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Pixels -> ground (X, Y), metres, through each frame's ground homography.

    Parameters
    ----------
    H_ground : ndarray of shape (T, 3, 3) or (3, 3)
        Ground (X, Y, 1), metres -> pixels (one matrix for a static camera).
    points : ndarray of shape (T, 2)
        Pixels; NaN rows allowed.

    Returns
    -------
    ndarray of shape (T, 2)
        NaN where the point or the homography is not finite.
    """
    H = np.asarray(H_ground, float)
    p = np.asarray(points, float)
    T = len(p)
    ph = np.c_[p, np.ones(T)]
    with np.errstate(all="ignore"):
        if H.ndim == 2:
            gi = ph @ np.linalg.inv(H).T
        else:
            okH = np.isfinite(H).all(axis=(1, 2))
            gi = np.full((T, 3), np.nan)
            if okH.any():
                gi[okH] = np.einsum("tij,tj->ti", np.linalg.inv(H[okH]), ph[okH])
        g = gi[:, :2] / gi[:, 2:3]
    g[~np.isfinite(g).all(axis=1)] = np.nan
    return g


def step_length(H_ground: np.ndarray, boxes: np.ndarray, period: float) -> float:
    """Metres she covers per step on the ground of a camera estimate: her foot point (bottom centre of
    the box) on the ground of each frame (:func:`ground_points`), then :func:`step_from_ground`.

    Parameters
    ----------
    H_ground : ndarray of shape (T, 3, 3) or (3, 3)
        Ground (X, Y, 1), metres -> pixels of each frame (one matrix for a static camera).
    boxes : ndarray of shape (T, 4)
        Pixels of the same frames; NaN rows allowed.
    period : float
        Frames per step (:func:`step_period`).

    Returns
    -------
    float
        Metres per step; NaN when too few frames have a ground point.
    """
    b = np.asarray(boxes, float)
    H = np.asarray(H_ground, float)
    if H.ndim == 3 and H.shape != (len(b), 3, 3):
        raise ValueError(f"step_length: H_ground must be (3, 3) or ({len(b)}, 3, 3), got {H.shape}")
    foot = np.c_[0.5 * (b[:, 0] + b[:, 2]) - 0.5, b[:, 3] - 0.5]
    return step_from_ground(ground_points(H, foot), period)
