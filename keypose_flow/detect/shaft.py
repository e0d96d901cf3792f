"""The golf club's shaft in the image, and the top of the backswing from it.

The shaft is the strongest straight edge of a golf frame that moves: OpenCV's line segment detector
(``cv2.createLineSegmentDetector``, LSD, von Gioi et al. 2012) finds the straight edges of a frame; the
static ones (the fairway's stripes, buildings: edges of the clip's median background) are left out by
keeping only segments whose points lie on the foreground (``|frame − background| > fg_threshold``); of
those near the golfer (his box, widened by the club's reach: ``reach`` box heights sideways and upwards),
the longest one of at least ``min_length`` box heights is the shaft (:func:`detect_shaft`). The body's
own edges are shorter (a shin is ~0.25 of the stature, the shaft ~0.6), and a blurred shaft in the
downswing is no segment at all: that frame has none (NaN).

The top (:func:`top_from_shaft`). The shaft's image angle θ (an undirected line: θ ∈ [0, π)) turns one
way through the backswing and back in the downswing. Between the address and the finish the angle is
unwrapped with period π over the frames that have a shaft (a gap of at most ``max_gap`` frames), median-
smoothed over 3 frames; the top is the frame, after the shaft has turned at least ``min_turn_deg`` from
its address angle, at which it turns furthest before it turns back by ``min_turn_back_deg`` — the
extreme of the unwrapped angle's excursion. With no such turn the image says nothing (None) and the
linker keeps its timing prior.

:func:`shaft_evidence` turns that into per-frame evidence for the linker (a Gaussian bump of ``sigma``
frames at the top).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ShaftTrack", "shaft_candidates", "track_shaft", "top_from_shaft", "shaft_evidence"]


@dataclass(frozen=True)
class ShaftTrack:
    """The shaft per frame.

    Attributes
    ----------
    segment : ndarray of shape (T, 4)
        ``(u0, v0, u1, v1)`` pixels of the frame (NaN where none was found).
    angle : ndarray of shape (T,)
        Image angle of the line, radians in [0, π) (``atan2(dv, du)`` mod π; NaN where none).
    length : ndarray of shape (T,)
        Pixels (NaN where none).
    """

    segment: np.ndarray
    angle: np.ndarray
    length: np.ndarray

    @property
    def found(self) -> np.ndarray:
        """(T,) bool: frames with a shaft."""
        return np.isfinite(self.angle)


def shaft_candidates(frame: np.ndarray, box, lsd=None, min_length: float = 0.2, reach: float = 0.5,
                     anchor: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Straight edges of one frame that could be the shaft.

    LSD on the grey frame within the golfer's box widened by ``reach`` box heights left, right and up;
    a candidate is at least ``min_length`` box heights long and has an end within the box widened by
    ``anchor`` box heights (the hands hold it).

    Returns
    -------
    segments : ndarray of shape (n, 4)
        ``(u0, v0, u1, v1)`` pixels, every segment at least ``min_length`` box heights long.
    candidate : ndarray of shape (n,) bool
        Those with an end at the golfer.

    Parameters
    ----------
    frame : ndarray of shape (H, W, 3) uint8 BGR
    box : (u0, v0, u1, v1)
        The golfer's box, pixels (head or raised hands to soles).
    lsd : cv2.LineSegmentDetector, optional
        Reused across frames (``cv2.createLineSegmentDetector()``).
    """
    import cv2

    lsd = lsd if lsd is not None else cv2.createLineSegmentDetector()
    u0, v0, u1, v1 = (float(x) for x in box)
    h = max(v1 - v0, 1.0)
    H, W = frame.shape[:2]
    x0, x1 = int(max(u0 - reach * h, 0)), int(min(u1 + reach * h, W))
    y0, y1 = int(max(v0 - reach * h, 0)), int(min(v1 + 0.05 * h, H))
    if x1 - x0 < 8 or y1 - y0 < 8:
        return np.zeros((0, 4)), np.zeros(0, bool)
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
    found = lsd.detect(np.ascontiguousarray(grey[y0:y1, x0:x1]))[0]
    if found is None:
        return np.zeros((0, 4)), np.zeros(0, bool)
    L = np.asarray(found, float).reshape(-1, 4) + np.array([x0, y0, x0, y0], float)
    length = np.hypot(L[:, 2] - L[:, 0], L[:, 3] - L[:, 1])
    a = anchor * h
    inside = [((L[:, j] >= u0 - a) & (L[:, j] <= u1 + a) & (L[:, j + 1] >= v0 - a) & (L[:, j + 1] <= v1 + a))
              for j in (0, 2)]
    long = length >= min_length * h
    return L[long], (inside[0] | inside[1])[long]


def _static(cands: list[np.ndarray], tol: float, fraction: float, angle_tol: float = np.deg2rad(3.0)
            ) -> list[np.ndarray]:
    """Per frame (n_t,) bool: the candidate lies on a line of the scene — a segment on the same line
    (angles within ``angle_tol``, each midpoint within ``tol`` px of the other's line; the ends vary as
    the golfer occludes it) recurs in at least ``fraction`` of the frames."""
    T = len(cands)
    allc = np.concatenate([c for c in cands if len(c)] or [np.zeros((0, 4))])
    fid = np.concatenate([np.full(len(c), t) for t, c in enumerate(cands) if len(c)] or [np.zeros(0, int)])

    def lines(c):
        d = c[:, 2:] - c[:, :2]
        th = np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)
        n = np.stack([-np.sin(th), np.cos(th)], 1)               # unit normals
        mid = 0.5 * (c[:, :2] + c[:, 2:])
        return th, n, mid

    tha, na, ma = lines(allc)
    out = []
    for c in cands:
        if not len(c):
            out.append(np.zeros(0, bool))
            continue
        th, n, mid = lines(c)
        dth = np.abs(th[:, None] - tha[None])
        dth = np.minimum(dth, np.pi - dth)
        off1 = np.abs(np.einsum("ik,jk->ij", n, ma) - np.sum(n * mid, 1)[:, None])     # other mids to this line
        off2 = np.abs(np.sum(na * ma, 1)[None] - np.einsum("jk,ik->ij", na, mid))      # this mid to the others
        match = (dth <= angle_tol) & (off1 <= tol) & (off2 <= tol)
        n_frames = np.array([len(np.unique(fid[m])) for m in match])
        out.append(n_frames >= fraction * T)
    return out


def track_shaft(frames: np.ndarray, boxes: np.ndarray, min_length: float = 0.2, reach: float = 0.5,
                anchor: float = 0.1, static_tol: float = 4.0, static_fraction: float = 0.4) -> ShaftTrack:
    """The shaft in every frame: the longest candidate (:func:`shaft_candidates`) that is not a line of the
    scene (one that recurs at the same place, ends within ``static_tol`` px, in at least
    ``static_fraction`` of the frames: the fairway's stripes, a building; the address hold is shorter).

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    boxes : ndarray of shape (T, 4) or (4,)
        The golfer's box per frame (or one for the clip), pixels; frames with a NaN box are skipped.
    min_length, reach, anchor : float
        :func:`shaft_candidates`.
    static_tol, static_fraction : float

    Returns
    -------
    ShaftTrack
    """
    import cv2

    T = len(frames)
    boxes = np.broadcast_to(np.asarray(boxes, float), (T, 4))
    lsd = cv2.createLineSegmentDetector()
    found = [shaft_candidates(frames[t], boxes[t], lsd, min_length, reach, anchor)
             if np.all(np.isfinite(boxes[t])) else (np.zeros((0, 4)), np.zeros(0, bool)) for t in range(T)]
    static = _static([f[0] for f in found], static_tol, static_fraction)
    seg = np.full((T, 4), np.nan)
    for t, ((c, cand), st) in enumerate(zip(found, static)):
        c = c[cand & ~st]
        if len(c):
            seg[t] = c[np.argmax(np.hypot(c[:, 2] - c[:, 0], c[:, 3] - c[:, 1]))]
    d = seg[:, 2:] - seg[:, :2]
    return ShaftTrack(segment=seg, angle=np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi),
                      length=np.hypot(d[:, 0], d[:, 1]))


def top_from_shaft(angle: np.ndarray, address: int, finish: int, max_gap: int = 2, min_turn_deg: float = 45.0,
                   min_turn_back_deg: float = 20.0) -> int | None:
    """The frame of the top of the backswing from the shaft's angle, or None (module docstring).

    Parameters
    ----------
    angle : ndarray of shape (T,)
        :attr:`ShaftTrack.angle` (NaN where no shaft).
    address, finish : int
        The swing's address and finish frames (the search runs between them).
    max_gap : int
        Frames without a shaft bridged by the unwrapping.
    min_turn_deg, min_turn_back_deg : float
        The backswing must turn the shaft this far from its address angle, and the downswing turn it back
        this far from the extreme, degrees.

    Returns
    -------
    int or None
    """
    a = np.asarray(angle, float)
    lo, hi = max(int(address), 0), min(int(finish), len(a) - 1)
    idx = [t for t in range(lo, hi + 1) if np.isfinite(a[t])]
    if len(idx) < 5:
        return None
    # the run of frames with a shaft from the address on (gaps of at most max_gap)
    run = [idx[0]]
    for t in idx[1:]:
        if t - run[-1] > max_gap + 1:
            break
        run.append(t)
    if len(run) < 5:
        return None
    f = np.asarray(run)
    th = np.unwrap(a[f], period=np.pi)
    if len(th) >= 3:                                  # 3-frame running median against single outliers
        th = np.concatenate([th[:1], np.median(np.stack([th[:-2], th[1:-1], th[2:]]), axis=0), th[-1:]])
    exc = th - th[:3].mean()
    sgn = np.sign(exc[np.argmax(np.abs(exc))])
    exc = sgn * exc
    k = int(np.argmax(exc))
    if np.degrees(exc[k]) < min_turn_deg:
        return None
    if k == len(exc) - 1 or np.degrees(exc[k] - exc[k:].min()) < min_turn_back_deg:
        # the shaft vanished (blur) at its extreme: the top is where it was last seen still turning out
        if k != len(exc) - 1:
            return None
    return int(f[k])


def shaft_evidence(n_frames: int, top: int | None, sigma: float) -> np.ndarray:
    """Per-frame evidence (T,) in [0, 1] that frame t is the top: ``exp(−(t − top)² / (2 σ²))`` (zeros when
    ``top`` is None)."""
    t = np.arange(n_frames, dtype=float)
    if top is None or sigma <= 0:
        return np.zeros(n_frames)
    return np.exp(-0.5 * ((t - float(top)) / float(sigma)) ** 2)
