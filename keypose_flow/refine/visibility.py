"""Is the person where the poses say, in every frame? Foreground support of the recovered body.

The synthesised background (static median or homography mosaic) says what each frame looks like
without the person. Where the rendered body of the recovered pose covers pixels that look like that
background, nothing in the image supports the pose there: the person is occluded or out of view (the
poses of those frames are only interpolated between detections), or the estimate has left the person.
This is the check that turns "half the key postures hidden" into a warning instead of silence: the
linker can bridge a hidden key posture with a look-alike one (for a walker seen from the side, the
mirror posture half a cycle away looks the same), but the frames where the person is hidden still show
only background under the body.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

from ..feet import mask_runs

__all__ = ["foreground_support", "low_support_runs"]


def foreground_support(frames: np.ndarray, backgrounds: np.ndarray, masks: np.ndarray, threshold: float,
                       ring: tuple[int, int] = (4, 14), seen: np.ndarray | None = None,
                       min_seen: float = 0.3) -> np.ndarray:
    """How much more the body's pixels differ from the background than the pixels around it do.

    The background of a moving camera is a mosaic of warped frames: on a textured ground a good share of
    the pixels differ from it by more than ``threshold`` with nobody there. So the fraction of differing
    pixels under the body is compared with the same fraction in a ring around the body (from ``ring[0]``
    to ``ring[1]`` pixels out): near 0 (or below) when the body covers background only.

    Parameters
    ----------
    frames, backgrounds : ndarray of shape (T, H, W, 3), uint8
        Video frames and the synthesised background of each frame.
    masks : ndarray of shape (T, H, W), bool
        Pixels of the rendered body of the recovered poses.
    threshold : float
        A pixel differs when its largest channel difference exceeds this (grey levels).
    ring : (int, int)
        Inner and outer distance of the comparison ring from the body, pixels (inner 0: no ring, the
        plain fraction under the body).
    seen : ndarray of shape (T, H, W) bool, optional
        Where the background shows the scene, not the person (:func:`keypose_flow.refine.seen.background_seen`):
        the fraction under the body is taken over those body pixels only.
    min_seen : float
        With ``seen``: a frame where fewer than this fraction of the body's pixels are seen is NaN.

    Returns
    -------
    ndarray of shape (T,)
        Fraction under the body minus fraction in the ring, in [-1, 1]; NaN where the mask is empty (no
        pose, or the body outside the image) or, with ``seen``, where too little of it is seen.
    """
    frames, backgrounds, masks = np.asarray(frames), np.asarray(backgrounds), np.asarray(masks, bool)
    if seen is not None and np.shape(seen) != masks.shape:
        raise ValueError(f"foreground_support: seen {np.shape(seen)} must have the masks' shape {masks.shape}")
    if frames.shape != backgrounds.shape or frames.shape[:3] != masks.shape:
        raise ValueError(f"foreground_support: frames {frames.shape}, backgrounds {backgrounds.shape} and masks "
                         f"{masks.shape} must cover the same (T, H, W)")
    r0, r1 = int(ring[0]), int(ring[1])
    k0 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r0 + 1, 2 * r0 + 1)) if r0 > 0 else None
    k1 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r1 + 1, 2 * r1 + 1)) if r0 > 0 else None
    out = np.full(len(frames), np.nan)
    H, W = masks.shape[1:3]
    pad = max(r1, 0) + 1
    rows_any, cols_any = masks.any(axis=2), masks.any(axis=1)          # (T, H), (T, W)
    for t in range(len(frames)):       # one frame at a time keeps the int16 difference small
        rs, cs = np.flatnonzero(rows_any[t]), np.flatnonzero(cols_any[t])
        if len(rs) == 0:
            continue
        # only the box of the body and the ring around it: a pixel farther than r1 from the body is in
        # neither, and dilating the box's mask gives the whole frame's dilation inside the box (the same
        # pixels, counted in the same order)
        y0, y1 = max(int(rs[0]) - pad, 0), min(int(rs[-1]) + pad + 1, H)
        x0, x1 = max(int(cs[0]) - pad, 0), min(int(cs[-1]) + pad + 1, W)
        m = masks[t, y0:y1, x0:x1]
        diff = np.abs(frames[t, y0:y1, x0:x1].astype(np.int16)
                      - backgrounds[t, y0:y1, x0:x1].astype(np.int16)).max(axis=2) > threshold
        if seen is not None:
            ms = m & seen[t, y0:y1, x0:x1]
            if ms.sum() < min_seen * m.sum():
                continue            # the background behind her was never seen: nothing to judge
            inside = float(diff[ms].mean())
        else:
            inside = float(diff[m].mean())
        if k0 is None:
            out[t] = inside
            continue
        m8 = m.astype(np.uint8)
        band = (cv2.dilate(m8, k1) > 0) & ~(cv2.dilate(m8, k0) > 0)
        out[t] = inside - (float(diff[band].mean()) if band.any() else 0.0)
    return out


def low_support_runs(support: np.ndarray, ratio: float, min_frames: int) -> tuple[list[tuple[int, int]], float]:
    """Runs of frames whose support falls below ``ratio`` × the median support.

    Parameters
    ----------
    support : ndarray of shape (T,)
        :func:`foreground_support` (NaN frames are neither low nor break a run's count).
    ratio : float
        A frame is low when its support is below ``ratio`` times the median over the finite frames.
    min_frames : int
        Shortest run reported.

    Returns
    -------
    runs : list of (first, last) frame indices, inclusive
    median : float
        The median support (NaN when no frame is finite).
    """
    s = np.asarray(support, float)
    fin = np.isfinite(s)
    if not fin.any():
        return [], float("nan")
    med = float(np.median(s[fin]))
    low = fin & (s < ratio * med)
    _, starts, stops = mask_runs(low[:, None])
    keep = (stops - starts) >= min_frames
    return [(int(a), int(b) - 1) for a, b in zip(starts[keep], stops[keep])], med
