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
way through the backswing, slows to a stop at the top and turns back in the downswing (where it is
mostly a blur). From the address on, the angle is unwrapped with period π over the frames that have a
shaft; the top is the middle of the frames at which it is within a few degrees of its furthest turn
(after turning at least ``min_turn_deg``). With no such turn the shaft says nothing (None).

The hands (:func:`top_from_motion`). The hands and the club stop at the top: the golfer's upper-body
frame-difference motion has its minimum between the address and the impact there. :func:`image_top`
combines the two; the golf linker (:mod:`keypose_flow.linking.golf`) times the swing's top by it.

The finish (:func:`finish_from_motion`). The hands stop again after the follow-through: the first
frame of the upper-body motion's low after the impact (the mocap's finish is the hands' slowest frame
0.25–1.5 s after it), before the whole body's still hold.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ShaftTrack", "shaft_candidates", "is_thin_bar", "track_shaft", "top_from_shaft", "top_from_motion", "image_top",
           "finish_from_motion"]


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
    a candidate is at least ``min_length`` box heights long, has an end within the box widened by
    ``anchor`` box heights (the hands hold it) and is the border of a thin bar (:func:`is_thin_bar`).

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
    L = L[long]
    cand = (inside[0] | inside[1])[long]
    for i in np.flatnonzero(cand):
        cand[i] = is_thin_bar(grey, L[i])
    return L, cand


def is_thin_bar(grey: np.ndarray, segment: np.ndarray, half_width: int = 2, side: int = 5,
                contrast: float = 8.0, fraction: float = 0.6) -> bool:
    """Whether a straight edge is one side of a thin bar (a shaft) rather than a step (a shirt's hem).

    Across the segment, at 9 points along it, the grey level within ``half_width`` px of it must be
    darker (or brighter) by ``contrast`` levels than *both* sides ``side`` px away — at ``fraction`` of
    the points. LSD puts a segment on each border of a bar; a step edge has one bright and one dark side.

    Parameters
    ----------
    grey : ndarray of shape (H, W)
    segment : ndarray of shape (4,)
        ``(u0, v0, u1, v1)`` pixels.
    """
    import cv2

    p0, p1 = np.asarray(segment[:2], float), np.asarray(segment[2:], float)
    d = p1 - p0
    n = np.linalg.norm(d)
    if n < 1:
        return False
    nrm = np.array([-d[1], d[0]]) / n
    s = np.linspace(0.1, 0.9, 9)[:, None]
    pts = p0 + s * d                                         # (9, 2)
    offs = np.arange(-(side + half_width), side + half_width + 1, dtype=float)
    xy = pts[:, None, :] + offs[None, :, None] * nrm          # (9, O, 2)
    prof = cv2.remap(np.ascontiguousarray(grey, dtype=np.float32), xy[..., 0].astype(np.float32),
                     xy[..., 1].astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    c = side + half_width                                    # index of offset 0
    ok = np.zeros(len(pts), bool)
    for centre in range(c - half_width, c + half_width + 1):   # the bar's middle, near the edge
        inner = prof[:, centre - 1:centre + 2]
        left, right = prof[:, centre - side], prof[:, min(centre + side, prof.shape[1] - 1)]
        dark = np.minimum(left, right) - inner.min(axis=1) > contrast
        bright = inner.max(axis=1) - np.maximum(left, right) > contrast
        ok |= dark | bright
    return bool(ok.mean() >= fraction)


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


def top_from_shaft(angle: np.ndarray, address: int, finish: int, max_gap: int = 8, min_turn_deg: float = 45.0,
                   plateau_deg: float = 10.0, spike_deg: float = 20.0) -> int | None:
    """The frame of the top of the backswing from the shaft's angle, or None (module docstring).

    The frames with a shaft between ``address`` and ``finish`` fall into runs (gaps of at most ``max_gap``
    frames); each run is unwrapped with period π and a frame more than ``spike_deg`` from both its
    neighbours is dropped (another edge). In the run whose shaft turns furthest from its first angles
    (at least ``min_turn_deg``), the top is the middle of the frames within ``plateau_deg`` of the
    furthest turn (the shaft slows to a stop there; in the downswing it is a blur, often no segment).

    Parameters
    ----------
    angle : ndarray of shape (T,)
        :attr:`ShaftTrack.angle` (NaN where no shaft).
    address, finish : int
        The swing's address frame and the end of the search (the impact, or the finish).
    max_gap : int
        Frames without a shaft bridged by the unwrapping.
    min_turn_deg, plateau_deg, spike_deg : float
        Degrees.

    Returns
    -------
    int or None
    """
    a = np.asarray(angle, float)
    lo, hi = max(int(address), 0), min(int(finish), len(a) - 1)
    idx = [t for t in range(lo, hi + 1) if np.isfinite(a[t])]
    runs, cur = [], idx[:1]
    for t in idx[1:]:
        if t - cur[-1] > max_gap + 1:
            runs.append(cur)
            cur = []
        cur.append(t)
    if cur:
        runs.append(cur)
    best = None
    for run in runs:
        r = _run_top(a, np.asarray(run), min_turn_deg, plateau_deg, spike_deg)
        if r is not None and (best is None or r[1] > best[1]):
            best = r
    return None if best is None else best[0]


def _run_top(a: np.ndarray, f: np.ndarray, min_turn_deg: float, plateau_deg: float, spike_deg: float):
    """(top frame, turn in degrees) of one run of frames with a shaft, or None."""
    if len(f) < 5:
        return None
    th = np.degrees(np.unwrap(a[f], period=np.pi))
    d_prev = np.abs(np.r_[np.inf, np.diff(th)])
    d_next = np.abs(np.r_[np.diff(th), np.inf])
    keep = (d_prev <= spike_deg) | (d_next <= spike_deg)
    f, th = f[keep], th[keep]
    if len(th) < 5:
        return None
    exc = th - np.median(th[:3])
    exc = exc * np.sign(exc[np.argmax(np.abs(exc))])
    k = int(np.argmax(exc))
    if exc[k] < min_turn_deg:
        return None
    near = exc >= exc[k] - plateau_deg
    i0 = k
    while i0 > 0 and near[i0 - 1]:
        i0 -= 1
    i1 = k
    while i1 < len(f) - 1 and near[i1 + 1]:
        i1 += 1
    if i1 == i0:                      # a single frame: no stop seen
        return None
    return int(round(0.5 * (f[i0] + f[i1]))), float(exc[k])


def _smooth(m: np.ndarray) -> np.ndarray:
    """3-frame running median, then 3-frame mean (ends kept)."""
    m = np.asarray(m, float)
    if len(m) < 3:
        return m.copy()
    med = np.concatenate([m[:1], np.median(np.stack([m[:-2], m[1:-1], m[2:]]), axis=0), m[-1:]])
    return np.concatenate([med[:1], (med[:-2] + med[1:-1] + med[2:]) / 3.0, med[-1:]])


def top_from_motion(motion: np.ndarray, address: int, finish: int, min_depth: float = 0.3,
                    impact: int | None = None) -> tuple[int | None, int | None]:
    """The top of the backswing and the impact from the golfer's frame-difference motion.

    The hands and the club stop at the top: between the address and the impact (the frame of largest
    motion of the swing) the motion of the golfer's upper body (smoothed over 3 frames) falls into a
    valley between the backswing's motion and the downswing's. The top is the deepest such valley —
    ``depth(t) = min(max motion from the address to t, motion at the impact) − motion(t)`` — which must
    be at least ``min_depth`` × (the impact's motion − the address's) deep, else the motion says nothing
    (the still address before the takeaway is no valley: nothing rose before it).

    Parameters
    ----------
    motion : ndarray of shape (T,)
        Fraction of changing pixels per frame (:func:`keypose_flow.linking.stillness.box_motion`) of the
        golfer's upper body.
    address, finish : int
        The swing's frames.
    min_depth : float
    impact : int, optional
        The impact if known (e.g. from the whole body's motion, where the hands and the club head are at
        the impact; the upper body's motion peaks when the arms pass through it); default the largest
        motion of ``motion`` between address and finish.

    Returns
    -------
    (top, impact) frames, each None when not found.
    """
    m = _smooth(motion)
    a, f = max(int(address), 0), min(int(finish), len(m) - 1)
    if f - a < 8:
        return None, None
    impact = a + int(np.argmax(m[a:f + 1])) if impact is None else int(impact)
    if not a < impact <= f:
        return None, None
    if impact - a < 4:
        return None, impact
    seg = m[a:impact + 1]
    # the deepest valley between the backswing's motion and the downswing's: depth(t) = min(highest motion
    # from the address to t, the impact's motion) - motion(t)
    rise = np.maximum.accumulate(seg)
    depth = np.minimum(rise, seg[-1]) - seg
    depth[:2] = depth[-2:] = -np.inf
    k = int(np.argmax(depth))
    if not np.isfinite(depth[k]) or depth[k] < min_depth * max(seg[-1] - seg[0], 1e-9):
        return None, impact
    lo = k
    while lo > 0 and seg[lo - 1] <= seg[k] + 1e-12:    # a flat valley: its middle
        lo -= 1
    hi = k
    while hi < len(seg) - 1 and seg[hi + 1] <= seg[k] + 1e-12:
        hi += 1
    return a + (lo + hi) // 2, impact


def image_top(motion: np.ndarray | None, angle: np.ndarray | None, address: int, finish: int,
              agree: int = 4, impact: int | None = None) -> tuple[int | None, str]:
    """The top from the hands (motion minimum, :func:`top_from_motion`) and the shaft (:func:`top_from_shaft`).

    Both found and within ``agree`` frames: their mean; one of them: that one (the motion's when they
    disagree: the shaft is lost more often, in blur and against the grass). ``impact``, when given, ends
    both searches (:func:`top_from_motion`).

    Returns
    -------
    (frame or None, source) with source ``"hands+shaft"``, ``"hands"``, ``"shaft"`` or ``"none"``.
    """
    t_m, impact = top_from_motion(motion, address, finish, impact=impact) if motion is not None else (None, impact)
    t_s = None
    if angle is not None:
        end = impact if impact is not None else finish
        t_s = top_from_shaft(angle, address, end)
    if t_m is not None and t_s is not None and abs(t_m - t_s) <= agree:
        return int(round(0.5 * (t_m + t_s))), "hands+shaft"
    if t_m is not None:
        return t_m, "hands"
    if t_s is not None:
        return t_s, "shaft"
    return None, "none"


def finish_from_motion(motion: np.ndarray, impact: int, fps: float, after: float = 0.25, within: float = 1.5,
                       level: float = 0.1, rise: float = 0.25, depth: float = 0.5) -> int | None:
    """The finish from the hands' stop after the impact (the golfer's upper-body motion), or None.

    The mocap's finish (:func:`keypose_flow.mocap.keyposes.golf_keyposes`) is the hands' slowest frame
    from ``after`` to ``within`` seconds after the impact; in the image the hands' speed is the golfer's
    upper-body frame-difference motion (smoothed over 3 frames). From the impact on it may rise once
    more (the arms pass through the upper body in the follow-through), then falls into the valley of the
    hands' stop; after it the hands may come down again (the motion rises). Within the window the
    valley is the first stretch that falls ``depth`` × the highest motion since the impact (the peak)
    below it and ends where the motion rises again by ``rise`` × (peak − the lowest since), or at the window's
    end; the finish is its first frame within ``level`` × (peak − valley bottom) of the bottom — the
    start of a flat hold rather than a noisy frame inside it. The whole body's still run (what the
    linker's held finish is) starts later: the hips and the trailing foot settle after the hands.

    Parameters
    ----------
    motion : ndarray of shape (T,)
        Fraction of changing pixels per frame of the golfer's upper body
        (:func:`keypose_flow.linking.stillness.box_motion`).
    impact : int
        The impact frame (the whole golfer's largest motion, :func:`top_from_motion`).
    fps : float
        Frames per second.
    after, within : float
        The window after the impact, seconds.
    level : float
        Fraction of the valley's depth above its bottom that still counts as the stop (tuned on the
        stress training swings g12-g18: 0.05 put the finish 1 frame late on all seven, 0.1 within 0-1).
    rise : float
        Fraction of the valley's depth by which the motion must rise again to end the valley.
    depth : float
        The valley must fall at least this fraction of the peak below it; a shallower one is not taken
        (the linked finish stays). At 0.3 the dip just after the impact passed for the stop on three
        stress swings (docs/notes/2026-12-18b-golf.md).

    Returns
    -------
    int or None
        None when the window holds fewer than 3 frames (the clip ends too soon) or the motion never falls
        ``depth`` below its peak in it (no clear stop).
    """
    m = _smooth(motion)
    impact = int(impact)
    a = impact + max(int(round(after * fps)), 1)
    b = min(impact + int(round(within * fps)) + 1, len(m))
    if b - a < 3 or impact < 0:
        return None
    peak = float(m[impact:a].max())
    bottom, k, fallen = np.inf, a, False
    for t in range(a, b):
        x = float(m[t])
        if not fallen and x > peak:
            peak, bottom, k = x, np.inf, t          # the follow-through's peak, inside the window
        if x < bottom:
            bottom, k = x, t
        fallen = fallen or bottom <= (1.0 - depth) * peak
        if fallen and x > bottom + rise * (peak - bottom):
            break                                   # the hands move again: the valley is over
    if not fallen:
        return None                                 # no clear stop in the window (a slow clip, or noise)
    start = a + int(np.argmax(m[a:k + 1] == m[a:k + 1].max())) if k > a else a
    seg = m[start:k + 1]
    return start + int(np.flatnonzero(seg <= bottom + level * (peak - bottom))[0])
