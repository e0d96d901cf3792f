"""Head and foot points of a walking person from her silhouette (static camera), for the calibration.

A person box (HOG's window shrunk to the person, or a foreground blob's box) only gives a centre column
and a top and bottom row. Its bottom is the lowest sole, which in mid-stride is the front foot, nearer
the camera than the body; its height changes over the gait cycle by several per cent; and it carries no
lean. Fitted to many frames, this is a biased and correlated measurement of the thing the calibration
models: a vertical segment of the person's stature standing on the ground below her body.

Lv, Zhao & Nevatia ("Camera calibration from video of a walking human", PAMI 2006) take the head and
foot points from the silhouette's principal axis at the frames where **the legs cross** (mid-stance:
the stance foot is under the head, the body is most nearly a vertical segment, and the silhouette is at
its narrowest). :func:`silhouette_axes` does that for a static camera:

1. The background is the per-pixel temporal median of the clip (on copies ``work_w`` pixels wide): a
   walker covers any one pixel for a small part of the clip.
2. Foreground: the largest colour difference from the background over the channels above ``5 sigma``
   of the frame's own difference noise (outside her box), cast shadows removed (darker than the
   background by a ratio of 0.35–0.92 with the same chromaticity: a shadow on the ground must not
   lower her feet); opened and closed.
3. In her box (grown by ``grow``), the connected component with the largest area inside the box; it
   must fill ``min_fill`` of the box and span ``min_span`` of its height.
4. The principal axis of that component (centroid and second moments); the head and foot points are
   where the axis crosses its top and bottom rows (pixel edges, as :func:`keypose_flow.calibration.box_points`).
5. Leg crossings: frames whose width / height (the component's second moment across the axis
   against its height) is the smallest within ``±cross_window`` frames and under the clip's median.

The result feeds :func:`keypose_flow.calibration.estimate_camera` as ``axes``: 2-D head-minus-foot
residuals (direction: the vertical vanishing point; length: horizon and scale) instead of the box's
1-D head row.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["silhouette_axes"]


def _median_background(small: np.ndarray, max_frames: int = 120) -> np.ndarray:
    idx = np.unique(np.linspace(0, len(small) - 1, min(len(small), max_frames)).round().astype(int))
    return np.median(small[idx], axis=0).astype(np.float32)


def silhouette_axes(frames: np.ndarray, boxes: np.ndarray, *, work_w: int = 320, grow: float = 0.25,
                    min_fill: float = 0.2, min_span: float = 0.75, max_tilt_deg: float = 15.0,
                    cross_window: int = 4, crossings_only: bool = True) -> dict[str, np.ndarray]:
    """Head and foot points of the person's silhouette in the frames where her legs cross.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3)
        uint8 BGR frames of a **static** camera.
    boxes : ndarray of shape (T, 4)
        The person's box per frame, ``(u0, v0, u1, v1)`` pixels of ``frames`` (exclusive end), NaN rows
        where she is not found.
    work_w : int
        The silhouettes are cut on copies this many pixels wide (never enlarged); the points are
        returned in the pixels of ``frames``.
    grow : float
        The box is grown by this fraction of its size on every side before the silhouette is cut.
    min_fill : float
        Smallest silhouette area, as a fraction of the box's area.
    min_span : float
        Smallest silhouette height, as a fraction of the box's height.
    max_tilt_deg : float
        A principal axis further than this from the image vertical is not a standing person.
    cross_window : int
        Half-width, frames, of the window in which a leg crossing is the narrowest frame.
    crossings_only : bool
        False keeps every frame with a silhouette (for inspection).

    Returns
    -------
    dict
        ``axes`` (T, 4): ``(head_u, head_v, foot_u, foot_v)`` pixels of ``frames``, NaN on frames not
        kept; ``ok`` (T,) bool: a silhouette was cut; ``crossing`` (T,) bool: kept as a leg crossing;
        ``ratio`` (T,): width / height of the silhouette (NaN without one).

    Raises
    ------
    ValueError
        ``frames`` not (T, H, W, 3) or ``boxes`` not (T, 4).
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"silhouette_axes: frames must be (T, H, W, 3) uint8, got {frames.shape}")
    T, H, W = frames.shape[:3]
    boxes = np.asarray(boxes, float)
    if boxes.shape != (T, 4):
        raise ValueError(f"silhouette_axes: boxes must be ({T}, 4), got {boxes.shape}")
    s = min(1.0, work_w / W)
    size = (max(int(round(W * s)), 16), max(int(round(H * s)), 16))
    sx, sy = size[0] / W, size[1] / H
    small = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_AREA) if s < 1 else f for f in frames])
    bg = _median_background(small)
    bg_grey = bg.mean(axis=2) + 1.0
    bg_chroma = bg / bg.sum(axis=2, keepdims=True).clip(1.0)
    k_open = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    k_close = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    axes = np.full((T, 4), np.nan)
    ok = np.zeros(T, bool)
    ratio = np.full(T, np.nan)
    for t in range(T):
        b = boxes[t]
        if not np.isfinite(b).all() or b[3] - b[1] < 4 or b[2] - b[0] < 2:
            continue
        bs = np.array([b[0] * sx, b[1] * sy, b[2] * sx, b[3] * sy])
        bw, bh = bs[2] - bs[0], bs[3] - bs[1]
        u0, v0 = max(int(np.floor(bs[0] - grow * bw)), 0), max(int(np.floor(bs[1] - grow * bh)), 0)
        u1, v1 = min(int(np.ceil(bs[2] + grow * bw)), size[0]), min(int(np.ceil(bs[3] + grow * bh)), size[1])
        if u1 - u0 < 3 or v1 - v0 < 6:
            continue
        img = small[t].astype(np.float32)
        diff = np.abs(img - bg).max(axis=2)
        outside = np.ones(diff.shape, bool)
        outside[v0:v1, u0:u1] = False
        sigma = 1.4826 * float(np.median(diff[outside])) if outside.any() else 2.0
        thr = max(12.0, 5.0 * sigma)
        roi = (slice(v0, v1), slice(u0, u1))
        fg = diff[roi] > thr
        ratio_grey = (img[roi].mean(axis=2) + 1.0) / bg_grey[roi]
        chroma = img[roi] / img[roi].sum(axis=2, keepdims=True).clip(1.0)
        shadow = (ratio_grey > 0.35) & (ratio_grey < 0.92) & (np.abs(chroma - bg_chroma[roi]).max(axis=2) < 0.03)
        m = (fg & ~shadow).astype(np.uint8)
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k_open)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k_close)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        if n < 2:
            continue
        # the component with the most pixels inside the (ungrown) box
        iu0, iv0 = int(max(bs[0] - u0, 0)), int(max(bs[1] - v0, 0))
        iu1, iv1 = int(min(bs[2] - u0, u1 - u0)), int(min(bs[3] - v0, v1 - v0))
        inner = lab[iv0:iv1, iu0:iu1]
        if inner.size == 0:
            continue
        counts = np.bincount(inner.ravel(), minlength=n)
        counts[0] = 0
        c = int(np.argmax(counts))
        if counts[c] < min_fill * bw * bh:
            continue
        vv, uu = np.nonzero(lab == c)
        top, bot = int(vv.min()), int(vv.max())
        if bot - top + 1 < min_span * bh:
            continue
        cu, cv_ = float(uu.mean()), float(vv.mean())
        cov = np.cov(np.stack([uu - cu, vv - cv_]))
        lam, vec = np.linalg.eigh(cov)
        d = vec[:, 1] if abs(vec[1, 1]) >= abs(vec[1, 0]) else vec[:, 0]
        if d[1] < 0:
            d = -d
        if np.degrees(np.arctan2(abs(d[0]), d[1])) > max_tilt_deg:
            continue
        # axis crossings of the top and bottom pixel edges (ROI pixels of the copy)
        vt, vb = top - 0.5, bot + 0.5
        ut = cu + d[0] / d[1] * (vt - cv_)
        ub = cu + d[0] / d[1] * (vb - cv_)
        minor = float(np.sqrt(max(np.min(lam), 0.0)))
        ratio[t] = minor / (bot - top + 1.0)
        # back to the pixels of frames: u = (u' + 0.5) / s - 0.5
        axes[t] = [(ut + u0 + 0.5) / sx - 0.5, (vt + v0 + 0.5) / sy - 0.5,
                   (ub + u0 + 0.5) / sx - 0.5, (vb + v0 + 0.5) / sy - 0.5]
        ok[t] = True
    crossing = ok.copy()
    if crossings_only and ok.any():
        med = float(np.nanmedian(ratio[ok]))
        r = np.where(ok, ratio, np.inf)
        for t in np.nonzero(ok)[0]:
            lo, hi = max(0, t - cross_window), min(T, t + cross_window + 1)
            crossing[t] = r[t] <= r[lo:hi].min() and r[t] <= med
        axes[~crossing] = np.nan
    return {"axes": axes, "ok": ok, "crossing": crossing, "ratio": ratio}
