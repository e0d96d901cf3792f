"""Background synthesis for the refiner's likelihood (step 7 of DESIGN.md).

* Static camera: the per-pixel median of the frames (:func:`static_median`).
* Moving camera: for each frame, warp ``k`` frames before and after it into it with the ground-plane
  (dominant-plane) homographies and take the per-pixel median in HSV (:func:`homography_mosaic`).

A moving person lands at a different place in every warped neighbour while the background stays put,
so the median keeps the background where the person moves by more than its width over the window.
The median of hue is taken on OpenCV's 0..179 scale without wrap-around handling: the median always
picks one of the samples, so it stays in the cluster of samples unless they split evenly across red.

Lighting drifts over a sequence (auto-exposure, clouds): a median mixes several exposures. Both
builders can therefore rescale the median to every frame with per-channel gains, the median ratio of
frame to background over the pixels (robust to the person and to shadows, which are a minority), see
:func:`match_gain`.

All images are uint8 BGR (H, W, 3), as OpenCV reads them.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

from ..params import param

__all__ = ["StaticMedianSettings", "MosaicSettings", "static_median", "static_backgrounds",
           "homography_mosaic", "relative_homographies", "masked_median", "match_gain"]

log = logging.getLogger(__name__)


@dataclass
class StaticMedianSettings:
    """The static-camera builder's settings (``background/static_median``'s parameters)."""

    max_frames: int = param(101, "at most this many regularly spaced frames enter the median", low=1)
    gain: bool = param(True, "rescale the median to every frame's exposure (per-channel median ratio)")


@dataclass
class MosaicSettings:
    """The moving-camera builder's settings (``background/homography_mosaic``'s parameters)."""

    k: int = param(6, "neighbours warped into each frame on each side", low=1)
    step: int = param(3, "frames between neighbours (the window spans k * step frames each side)", low=1)
    min_samples: int = param(3, "pixels seen by fewer warped frames keep the frame's own colour", low=1)
    gain: bool = param(True, "rescale each median to its frame's exposure (per-channel median ratio)")


def _is_lazy(a) -> bool:
    """A lazy array of the engine (read in chunks from disk): kept lazy, never read whole."""
    return not isinstance(a, np.ndarray) and hasattr(a, "iter_chunks") and hasattr(a, "shape") \
        and hasattr(a, "dtype")


def _check_frames(frames: np.ndarray, where: str) -> np.ndarray:
    if not _is_lazy(frames):
        frames = np.asarray(frames)
    if len(frames.shape) != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"{where}: frames must be uint8 of shape (T, H, W, 3) BGR, got "
                         f"{frames.dtype} {frames.shape}; convert with np.asarray(frames, np.uint8)")
    if len(frames) == 0:
        raise ValueError(f"{where}: no frames given; pass at least one frame")
    return frames


def _out(out, shape: tuple, where: str):
    """The array the per-frame results are written into (in frame order): ``out`` or a new ndarray."""
    if out is None:
        return np.empty(shape, np.uint8)
    if tuple(out.shape) != tuple(shape):
        raise ValueError(f"{where}: out has shape {tuple(out.shape)}, the frames {tuple(shape)}; "
                         f"allocate it like the frames")
    return out


def _blocks(frames, n: int = 16):
    """``(start, block)`` of consecutive frames (a lazy array's chunks, an ndarray's slices)."""
    if _is_lazy(frames):
        yield from frames.iter_chunks()
        return
    for s in range(0, len(frames), n):
        yield s, frames[s:s + n]


def static_median(frames: np.ndarray, max_frames: int = StaticMedianSettings.max_frames,
                  frame_step: int | None = None) -> np.ndarray:
    """Per-pixel median background of a static camera.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
    max_frames : int
        At most this many frames enter the median (regularly spaced over the sequence) to bound the
        memory and time; the median of a regular subsample is the same estimator.
    frame_step : int, optional
        Explicit frame step (overrides ``max_frames``).

    Returns
    -------
    background : ndarray of shape (H, W, 3), uint8 BGR
        The same image is the background of every frame.
    """
    frames = _check_frames(frames, "static_median")
    if frame_step is None:
        frame_step = max(1, int(np.ceil(len(frames) / max(1, max_frames))))
    sub = np.asarray(frames[::frame_step])
    # median of uint8 along axis 0; np.median returns the mean of the two middle values for even n
    med = np.median(sub, axis=0)
    return np.clip(np.round(med), 0, 255).astype(np.uint8)


def match_gain(background: np.ndarray, frame: np.ndarray, valid: np.ndarray | None = None,
               min_level: float = 20.0) -> np.ndarray:
    """Rescale a background's channels to a frame's exposure.

    Parameters
    ----------
    background, frame : ndarray of shape (H, W, 3), uint8 BGR
    valid : ndarray of shape (H, W) bool, optional
        Pixels allowed in the estimate.
    min_level : float
        Background levels below this are too dark for a ratio and are left out.

    Returns
    -------
    ndarray of shape (H, W, 3), uint8
        ``background * g`` with ``g_c = median(frame_c / background_c)`` (clipped to [0.5, 2]).
    """
    bs, fs = cv2.split(np.ascontiguousarray(background)), cv2.split(np.ascontiguousarray(frame))
    ok = np.minimum.reduce(bs) > min_level
    if valid is not None:
        ok &= valid
    if ok.sum() < 100:
        return background.copy()
    # one contiguous channel at a time (the same values as the median along axis 0 of f / b)
    g = np.array([np.median(fc[ok].astype(np.float32) / bc[ok].astype(np.float32))
                  for fc, bc in zip(fs, bs)], np.float32)
    g = np.clip(g, 0.5, 2.0)
    return cv2.transform(background, np.diag(g.astype(np.float32)))


def static_backgrounds(frames: np.ndarray, max_frames: int = StaticMedianSettings.max_frames,
                       gain: bool = StaticMedianSettings.gain, person_masks: np.ndarray | None = None,
                       min_samples: int = MosaicSettings.min_samples, out=None) -> np.ndarray:
    """Per-frame backgrounds of a static camera: the median image, gain-matched to every frame.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
    max_frames : int
        See :func:`static_median`.
    gain : bool
        Rescale the median to each frame's exposure (:func:`match_gain`); False repeats the median.
    person_masks : ndarray of shape (T, H, W) bool, optional
        Where the person may be in every frame (e.g. the initial poses rendered with a margin): those
        samples are left out of the median. Pixels with fewer than ``min_samples`` samples left (the
        golfer who never moves away) fall back to the plain median.
    min_samples : int
    out : array-like of shape (T, H, W, 3) uint8, optional
        Written frame by frame in order (an ndarray, or a stage's ``ctx.allocate`` spool for a long
        clip); default a new ndarray. ``frames`` may be a lazy array: it is read in chunks.

    Returns
    -------
    ndarray of shape (T, H, W, 3), uint8 BGR
        ``out``.
    """
    frames = _check_frames(frames, "static_backgrounds")
    med = static_median(frames, max_frames=max_frames)
    if person_masks is not None:
        step = max(1, int(np.ceil(len(frames) / max(1, max_frames))))
        mm, count = masked_median(np.asarray(frames[::step]), ~np.asarray(person_masks[::step], bool))
        ok = count >= min_samples
        med = med.copy()
        med[ok] = np.clip(np.round(mm[ok]), 0, 255).astype(np.uint8)
    res = _out(out, tuple(frames.shape), "static_backgrounds")
    for s, block in _blocks(frames):
        for j, f in enumerate(block):
            res[s + j] = match_gain(med, f) if gain else med
    return res


def relative_homographies(H_pair: np.ndarray, i: int, offsets: np.ndarray) -> np.ndarray:
    """Homographies ``H[i <- i + o]`` by chaining frame-to-frame homographies.

    Parameters
    ----------
    H_pair : ndarray of shape (T, 3, 3)
        ``H_pair[t]`` maps pixels of frame t-1 to frame t (identity at t = 0).
    i : int
        Target frame.
    offsets : ndarray of shape (n,) int
        Source frame offsets (may be negative); ``i + o`` must lie in [0, T).

    Returns
    -------
    ndarray of shape (n, 3, 3)
        Pixels of frame ``i + o`` -> pixels of frame ``i``.
    """
    out = np.empty((len(offsets), 3, 3))
    for n, o in enumerate(np.asarray(offsets, int)):
        H = np.eye(3)
        if o < 0:       # j = i + o < i: H[i<-j] = H_pair[i] ... H_pair[j+1]
            for t in range(i + o + 1, i + 1):
                H = H_pair[t] @ H
        elif o > 0:     # j > i: H[i<-j] = inv(H[j<-i])
            F = np.eye(3)
            for t in range(i + 1, i + o + 1):
                F = H_pair[t] @ F
            H = np.linalg.inv(F)
        out[n] = H / H[2, 2]
    return out


def _merge_exchange_pairs(n: int) -> list[tuple[int, int]]:
    """Comparators (i, j), i < j, of Batcher's merge-exchange sorting network for n inputs
    (Knuth, TAOCP vol. 3, algorithm 5.2.2 M): applying ``min -> i, max -> j`` in order sorts."""
    pairs: list[tuple[int, int]] = []
    if n < 2:
        return pairs
    t = int(np.ceil(np.log2(n)))
    p = 1 << (t - 1)
    while p > 0:
        q, r, d = 1 << (t - 1), 0, p
        while True:
            pairs.extend((i, i + d) for i in range(n - d) if i & p == r)
            if q == p:
                break
            d, q, r = q - p, q >> 1, p
        p >>= 1
    return pairs


def _sorted_planes(planes: list[np.ndarray]) -> list[np.ndarray]:
    """Element-wise sort of n equally shaped arrays (a sorting network of np.minimum/np.maximum)."""
    s = list(planes)
    spare = np.empty_like(s[0]) if s else None
    for i, j in _merge_exchange_pairs(len(s)):
        np.minimum(s[i], s[j], out=spare)
        np.maximum(s[i], s[j], out=s[j])
        s[i], spare = spare, s[i]
    return s


def masked_median(stack: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel median of the valid samples of a stack.

    Parameters
    ----------
    stack : ndarray of shape (n, H, W, C)
        Samples (any real dtype).
    valid : ndarray of shape (n, H, W) bool
        Which samples count.

    Returns
    -------
    median : ndarray of shape (H, W, C) float32
        Lower median of the valid samples (NaN where none is valid).
    count : ndarray of shape (H, W) int
        Number of valid samples per pixel.

    Notes
    -----
    uint8 stacks are sorted by a sorting network of element-wise minima and maxima on the samples
    (invalid ones set to 255, which sorts them after every valid sample without changing the value
    at any rank below the count): exact, and several times faster than ``np.sort`` along the sample
    axis. Other dtypes are sorted with ``np.sort`` (invalid samples as +inf).
    """
    stack = np.asarray(stack)
    valid = np.asarray(valid, bool)
    count = valid.sum(axis=0)
    idx = np.maximum(count - 1, 0) // 2     # lower median
    n = len(stack)
    if stack.dtype == np.uint8 and n > 0:
        inv = (~valid).view(np.uint8) * np.uint8(255)
        planes = [stack[m].copy() if valid[m].all() else
                  np.maximum(stack[m], inv[m][..., None]) for m in range(n)]
        s = _sorted_planes(planes)
        med = s[(n - 1) // 2].astype(np.float32)
        odd = idx != (n - 1) // 2               # pixels missing samples (image borders)
        if odd.any():
            where = np.flatnonzero(odd)
            C = stack.shape[-1]
            sel = np.stack([a.reshape(-1, C)[where] for a in s])      # (n, K, C)
            pick = np.take_along_axis(sel, idx.ravel()[where][None, :, None].repeat(C, -1), axis=0)[0]
            med.reshape(-1, C)[where] = pick
    else:
        x = stack.astype(np.float32)
        x[~valid] = np.inf                      # invalid samples sort to the end
        x.sort(axis=0)
        med = np.take_along_axis(x, idx[None, :, :, None].repeat(x.shape[-1], axis=-1), axis=0)[0]
    med[count == 0] = np.nan
    return med, count


def homography_mosaic(frames: np.ndarray, H_pair: np.ndarray, k: int = MosaicSettings.k,
                      step: int = MosaicSettings.step, min_samples: int = MosaicSettings.min_samples,
                      gain: bool = MosaicSettings.gain, person_masks: np.ndarray | None = None,
                      out=None, targets: tuple[int, int] | None = None) -> np.ndarray:
    """Background of every frame of a moving camera by warping neighbours into it.

    The frames are read through a sliding window of ``2 k step + 1`` frames (each frame once, in
    order), so ``frames`` may be a lazy array of a long clip and ``out`` a spool: memory does not grow
    with the clip.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
    H_pair : ndarray of shape (T, 3, 3)
        ``H_pair[t]``: pixels of frame t-1 -> frame t (registration artefact; identity at t = 0).
    k : int
        Number of neighbours taken on each side.
    step : int
        Frame distance between neighbours (the window spans ``k * step`` frames on each side), so
        the person has moved away from the pixels it covers in frame t.
    min_samples : int
        Pixels seen by fewer warped neighbours than this keep the frame's own colour.
    gain : bool
        Rescale each median to its frame's exposure (:func:`match_gain`).
    person_masks : ndarray of shape (T, H, W) bool, optional
        Where the person may be in every frame (the initial poses with a margin): those samples are
        warped along and left out; where fewer than ``min_samples`` remain, all samples are used.
    out : array-like of shape (T, H, W, 3) uint8, optional
        Written frame by frame in order (default a new ndarray).
    targets : (lo, hi), optional
        Only frames ``lo .. hi − 1`` get a background (the others are neighbours only; ``out`` then has
        ``hi − lo`` frames): a split of the clip over workers, each result equal to the whole run's.

    Returns
    -------
    backgrounds : ndarray of shape (T, H, W, 3) (``hi − lo`` frames with ``targets``), uint8 BGR
        Median in HSV of the frame and its warped neighbours, converted back to BGR (``out``).
    """
    frames = _check_frames(frames, "homography_mosaic")
    T, h, w, _ = frames.shape
    H_pair = np.asarray(H_pair, float)
    if H_pair.shape != (T, 3, 3):
        raise ValueError(f"homography_mosaic: H_pair must have shape ({T}, 3, 3) like the frames, "
                         f"got {H_pair.shape}; pass registration['H_pair']")
    if k < 1 or step < 1:
        raise ValueError(f"homography_mosaic: k and step must be >= 1, got k={k}, step={step}")
    ones = np.ones((h, w), np.uint8)
    lo, hi = (0, T) if targets is None else (max(0, int(targets[0])), min(T, int(targets[1])))
    res = _out(out, (hi - lo, h, w, 3), "homography_mosaic")
    base = np.arange(-k, k + 1) * step
    win: dict[int, np.ndarray] = {}      # the frames of the current window (BGR)
    win_hsv: dict[int, np.ndarray] = {}
    reader = _blocks(frames)
    read_to = 0                          # frames [0, read_to) have been read
    for i in range(lo, hi):
        need = min(T, i + k * step + 1)
        while read_to < need:
            s0, block = next(reader)
            for j, f in enumerate(block):
                win[s0 + j] = np.ascontiguousarray(f)
            read_to = s0 + len(block)
        for t in [t for t in win if t < i - k * step]:
            del win[t]
            win_hsv.pop(t, None)
        if i not in win_hsv:
            win_hsv[i] = cv2.cvtColor(win[i], cv2.COLOR_BGR2HSV)
        offs = base[(i + base >= 0) & (i + base < T)]
        Hs = relative_homographies(H_pair, i, offs)
        stack = np.empty((len(offs), h, w, 3), np.uint8)
        valid = np.empty((len(offs), h, w), bool)
        free = np.ones((len(offs), h, w), bool) if person_masks is not None else None
        for n, (o, H) in enumerate(zip(offs, Hs)):
            if o == 0:
                stack[n] = win_hsv[i]
                valid[n] = True
                if free is not None:
                    free[n] = ~person_masks[i]
                continue
            # warp BGR (interpolating hue across its wrap would be wrong), then convert
            warped = cv2.warpPerspective(win[i + o], H, (w, h), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            stack[n] = cv2.cvtColor(warped, cv2.COLOR_BGR2HSV)
            m = cv2.warpPerspective(ones, H, (w, h), flags=cv2.INTER_NEAREST,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            valid[n] = cv2.erode(m, np.ones((3, 3), np.uint8)) > 0
            if free is not None:
                pm = cv2.warpPerspective(person_masks[i + o].astype(np.uint8), H, (w, h),
                                         flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                                         borderValue=0)
                free[n] = pm == 0
        if free is None:
            med, count = masked_median(stack, valid)
        else:
            # the person-free median where it has enough samples; elsewhere the median of all the
            # valid samples, computed on those pixels only
            med, count_f = masked_median(stack, valid & free)
            rest = np.flatnonzero(count_f < min_samples)
            count = count_f.copy()
            if len(rest):
                sub = stack.reshape(len(offs), h * w, 3)[:, rest]
                med_r, count_r = masked_median(sub[:, :, None], valid.reshape(len(offs), -1)[:, rest, None])
                med.reshape(-1, 3)[rest] = med_r[:, 0]
                count.reshape(-1)[rest] = count_r[:, 0]
        few = count < min_samples
        med[few] = win_hsv[i][few]
        bgr = cv2.cvtColor(np.clip(np.round(med), 0, 255).astype(np.uint8), cv2.COLOR_HSV2BGR)
        res[i - lo] = match_gain(bgr, win[i], valid=~few) if gain else bgr
    return res
