"""Person tracks of a video: HOG detections (and, for a static camera, background subtraction) linked
over time, and the target person's box in every frame.

The contract (consumed by ``keypose_flow.calibration.estimate_camera`` and the ``filter/person_track``
stage): ``boxes (T, 4)`` float (u0, v0, u1, v1) in pixels of the frames given, NaN rows where the target
is not found (hidden, out of view, or before/after it is seen).

Steps (:func:`track_person`):

1. **Camera motion** (:func:`camera_motion`): the background's image motion (median Lucas–Kanade flow
   of corners over 10-frame hops); the camera is static when the median per-frame motion is under
   ``static_shift_px`` and the accumulated motion under ``static_drift_px``.
2. **Whole-frame search** every ``full_every`` frames: :func:`keypose_flow.persons.hog.detect_people`
   on a copy ``full_height`` pixels high.
3. **Tracks**: the whole-frame detections linked greedily in time (centre distance against the box
   height, height ratio, up to ``max_skip`` missed searches). The **target** is the most persistent
   track (most detections; then the highest summed score), or the track nearest ``hint`` (a box in one
   frame, e.g. ``person: {frame, box}`` of camera.yaml).
4. **Around the target**: every ``roi_every`` frames between its first and last sighting, a search in a
   window around the box interpolated from the track, at its scale.
5. For a static camera, foreground blobs of ``cv2.createBackgroundSubtractorMOG2`` that overlap the
   track fill frames where HOG missed.
6. The detected boxes, shrunk from HOG's window to the person (``height_factor``, ``width_factor``), are
   median-filtered over time and interpolated across gaps of at most ``max_gap`` frames; longer gaps
   and frames beyond the first/last sighting stay NaN and are reported as hidden.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Iterable, Sequence

from keypose_flow.lazy import cv2
import numpy as np

from ..person_config import PersonConfig
from .hog import WIN_H, detect_people

__all__ = ["PersonConfig", "PersonTrack", "camera_motion", "pair_homographies", "track_person", "box_iou", "hidden_runs",
           "resize_for_person", "articulation", "others_near", "join_continuations", "JOIN_MAX_GAP_S",
           "JOIN_MAX_COLOUR"]


@dataclass
class PersonTrack:
    """The target person over a clip.

    Attributes
    ----------
    boxes : ndarray of shape (T, 4)
        (u0, v0, u1, v1) of the person, pixels of the frames given; NaN where not found.
    found : ndarray of shape (T,) bool
        A detection (HOG or foreground) at this frame; False where the box is interpolated or NaN.
    source : ndarray of shape (T,) int
        0 none / interpolated, 1 HOG, 2 foreground.
    score : ndarray of shape (T,)
        HOG score at detected frames (NaN elsewhere).
    static : bool
        The camera was judged (or said to be) static.
    shift_px : ndarray of shape (T, 2)
        Image shift (du, dv) from the previous frame, pixels of the frames given (0 at t = 0).
    tracks : ndarray of shape (N, T, 4)
        Every candidate track's raw detections at the whole-frame searches (NaN elsewhere), pixels; the
        target is ``tracks[target]``.
    target : int
        Index of the target in ``tracks`` (−1 when there is none).
    success : bool
        False when no person was found at all.
    message : str
    full_frames : ndarray of shape (F,) int
        The frames searched whole.
    detections : ndarray of shape (T, 4)
        The target's detected boxes (person-sized, before filtering, interpolation or ``hold``), NaN on
        frames without a detection.
    """

    boxes: np.ndarray
    found: np.ndarray
    source: np.ndarray
    score: np.ndarray
    static: bool
    shift_px: np.ndarray
    tracks: np.ndarray
    target: int
    success: bool
    message: str
    full_frames: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    detections: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

    def to_artefact(self) -> dict:
        """Plain dict of arrays and scalars (the ``persons`` artefact)."""
        return {"boxes": self.boxes, "found": self.found, "source": self.source, "score": self.score,
                "static": bool(self.static), "shift_px": self.shift_px, "tracks": self.tracks,
                "target": int(self.target), "success": bool(self.success), "message": self.message,
                "full_frames": self.full_frames, "detections": self.detections}


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of boxes ``a (..., 4)`` and ``b (..., 4)`` (broadcast); NaN boxes give 0."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    lt = np.maximum(a[..., :2], b[..., :2])
    rb = np.minimum(a[..., 2:], b[..., 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=-1)
    area = lambda x: np.prod(np.clip(x[..., 2:] - x[..., :2], 0, None), axis=-1)  # noqa: E731
    union = area(a) + area(b) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(union > 0, inter / union, 0.0)
    return np.nan_to_num(out)


def others_near(boxes: np.ndarray, tracks: np.ndarray, target: int, near: float = 0.6,
                same_iou: float = 0.5) -> np.ndarray:
    """Frames where another person is seen next to the target: where the track may have switched.

    Another candidate track's whole-frame sighting counts when its centre lies within ``near`` of the
    target box's height of the target box's centre and it is not the target herself (IoU with her box
    under ``same_iou``: a fragment of her own track overlaps her box). Around such a frame a search
    near her predicted box sees both, and an identity switch (a passer-by, a person standing where she
    passes) cannot be told from her boxes alone.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        The target's boxes (u0, v0, u1, v1), pixels; NaN where she is not found.
    tracks : ndarray of shape (N, T, 4)
        Every candidate track's whole-frame sightings, the same pixels (NaN elsewhere).
    target : int
        Index of the target in ``tracks`` (−1: none).
    near : float
        Centre distance, fraction of the target box height.
    same_iou : float
        IoU at or above which a sighting is the target herself.

    Returns
    -------
    ndarray of shape (K,) int
        The frames, increasing (empty when nobody else comes near).
    """
    b = np.asarray(boxes, float)
    tr = np.asarray(tracks, float)
    if tr.ndim != 3 or len(tr) < 2 or len(b) != tr.shape[1]:
        return np.zeros(0, int)
    others = np.delete(tr, target, axis=0) if 0 <= target < len(tr) else tr
    have = np.isfinite(b).all(axis=1)[None] & np.isfinite(others).all(axis=2)
    h = np.maximum(b[:, 3] - b[:, 1], 1.0)[None]
    c_t = (b[:, :2] + b[:, 2:]) / 2
    c_o = (others[..., :2] + others[..., 2:]) / 2
    with np.errstate(invalid="ignore"):
        d = np.linalg.norm(c_o - c_t[None], axis=-1) / h
    io = box_iou(others, b[None])
    hit = have & (np.nan_to_num(d, nan=np.inf) < near) & (io < same_iou)
    return np.flatnonzero(hit.any(axis=0)).astype(int)


def hidden_runs(boxes: np.ndarray, found: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Runs ``[start, stop)`` of frames where the box is NaN (and, if ``found`` is given, inside the span
    between the first and last detection where the box is only interpolated are *not* counted)."""
    miss = ~np.isfinite(np.asarray(boxes, float)).all(axis=1)
    runs, t, T = [], 0, len(miss)
    while t < T:
        if miss[t]:
            s = t
            while t < T and miss[t]:
                t += 1
            runs.append((s, t))
        else:
            t += 1
    return runs


def camera_motion(frames: np.ndarray, width: int = 320, gap: int = 10) -> np.ndarray:
    """Image motion of the background (pixels of the frames given per frame), (T, 2) (du, dv).

    Corners of frame t (``cv2.goodFeaturesToTrack`` on a grey copy ``width`` pixels wide) are followed to
    frame t + ``gap`` with pyramidal Lucas–Kanade; the median displacement (robust to a person covering
    less than half the corners) divided by ``gap`` is the motion of the frames in between. 0 at t = 0.
    """
    T, H, W = frames.shape[:3]
    s = min(1.0, width / W)
    size = (max(int(W * s), 16), max(int(H * s), 16))
    grey = lambda f: cv2.cvtColor(cv2.resize(f, size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2GRAY)  # noqa: E731
    out = np.zeros((T, 2))
    gap = max(1, min(gap, T - 1)) if T > 1 else 1
    t = 0
    while t + 1 < T:
        t2 = min(t + gap, T - 1)
        g0, g1 = grey(frames[t]), grey(frames[t2])
        pts = cv2.goodFeaturesToTrack(g0, maxCorners=300, qualityLevel=0.01, minDistance=5)
        d = np.zeros(2)
        if pts is not None and len(pts) >= 8:
            nxt, st, _ = cv2.calcOpticalFlowPyrLK(g0, g1, pts, None, winSize=(21, 21), maxLevel=3)
            ok = st.ravel() == 1
            if ok.sum() >= 8:
                d = np.median((nxt - pts).reshape(-1, 2)[ok], axis=0)
        out[t + 1:t2 + 1] = d / s / (t2 - t)
        t = t2
    return out


def pair_homographies(frames: np.ndarray, boxes: np.ndarray | None = None, width: int = 320,
                      seed: int = 0) -> np.ndarray:
    """Background homographies between consecutive frames, pixels of frame t−1 -> frame t, (T, 3, 3)
    (identity at t = 0 and where too few corners are followed).

    Corners (``goodFeaturesToTrack`` on grey copies ``width`` pixels wide, outside the person's box
    when ``boxes`` is given) followed by pyramidal Lucas–Kanade; ``cv2.findHomography`` with RANSAC.
    For a panning camera every scene point moves by the same homography; for a travelling one this is
    the dominant plane's. OpenCV's RANSAC draws from the thread's ``cv::theRNG()``, which carries the
    state of whatever ran before in the thread: it is seeded with ``seed`` first (same inputs, same
    result, whatever the stage order).
    """
    cv2.setRNGSeed(int(seed))
    T, H, W = frames.shape[:3]
    s = min(1.0, width / W)
    size = (max(int(W * s), 16), max(int(H * s), 16))
    S = np.array([[s, 0, 0.5 * s - 0.5], [0, s, 0.5 * s - 0.5], [0, 0, 1.0]])
    Si = np.linalg.inv(S)
    out = np.repeat(np.eye(3)[None], T, axis=0)
    prev = None
    for t in range(T):
        g = cv2.cvtColor(cv2.resize(frames[t], size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2GRAY)
        if prev is not None:
            mask = np.full(prev.shape, 255, np.uint8)
            if boxes is not None and np.isfinite(boxes[t - 1]).all():
                b = np.asarray(boxes[t - 1], float) * s
                mask[max(int(b[1]) - 4, 0):int(b[3]) + 4, max(int(b[0]) - 4, 0):int(b[2]) + 4] = 0
            pts = cv2.goodFeaturesToTrack(prev, maxCorners=400, qualityLevel=0.01, minDistance=5, mask=mask)
            if pts is not None and len(pts) >= 12:
                nxt, st, _ = cv2.calcOpticalFlowPyrLK(prev, g, pts, None, winSize=(21, 21), maxLevel=3)
                ok = st.ravel() == 1
                if ok.sum() >= 12:
                    Hs, inl = cv2.findHomography(pts.reshape(-1, 2)[ok], nxt.reshape(-1, 2)[ok], cv2.RANSAC, 1.0)
                    if Hs is not None and inl is not None and inl.sum() >= 10:
                        Ho = Si @ Hs @ S
                        out[t] = Ho / Ho[2, 2]
        prev = g
    return out


def articulation(frames: np.ndarray, t: int, box: np.ndarray, gap: int = 7, work_h: float = 64.0) -> float:
    """How much a person box's contents change shape between frame t and frame t ± ``gap``.

    The crop of ``box`` at frame t (grey, at most ``work_h`` pixels high) is searched by normalised
    cross-correlation (``cv2.matchTemplate``, ``TM_CCOEFF_NORMED``) in frame t + gap (t − gap near the
    end) within 0.4 of the box height around it; the value is 1 − the best correlation. A rigid object
    (a standing person, a sign, a tree trunk) that only moves in the image scores near 0; a walker,
    whose legs and arms swing and who moves against the background, scores 0.4–0.65 on the rendered
    scenes (standing people 0.01–0.3).

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    t : int
        Frame of the box.
    box : ndarray of shape (4,)
        (u0, v0, u1, v1), pixels of ``frames``.
    gap : int
        Frames to the second look.
    work_h : float
        Height the crop is reduced to (speed).

    Returns
    -------
    float
        In [0, 2]; NaN when the box is (nearly) outside the image or the clip is too short.
    """
    T, H, W = frames.shape[:3]
    if T < 2 or not np.isfinite(box).all():
        return float("nan")
    t2 = t + gap if t + gap < T else t - gap
    t2 = int(np.clip(t2, 0, T - 1))
    if t2 == t:
        return float("nan")
    b = np.asarray(box, float)
    h = b[3] - b[1]
    s = min(1.0, work_h / max(h, 1.0))
    m = 0.4 * h + 4
    X0, Y0 = int(max(b[0] - m, 0)), int(max(b[1] - m, 0))
    X1, Y1 = int(min(b[2] + m, W)), int(min(b[3] + m, H))
    u0, v0, u1, v1 = int(max(b[0], 0)), int(max(b[1], 0)), int(min(b[2], W)), int(min(b[3], H))
    if u1 - u0 < 6 or v1 - v0 < 10:
        return float("nan")

    def grey(img):
        g = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2GRAY).astype(np.float32)
        if s < 1.0:
            g = cv2.resize(g, (max(int(round(g.shape[1] * s)), 1), max(int(round(g.shape[0] * s)), 1)),
                           interpolation=cv2.INTER_AREA)
        return g

    crop = grey(frames[t, v0:v1, u0:u1])
    reg = grey(frames[t2, Y0:Y1, X0:X1])
    if reg.shape[0] < crop.shape[0] or reg.shape[1] < crop.shape[1] or crop.std() < 1e-3:
        return float("nan")
    r = cv2.matchTemplate(reg, crop, cv2.TM_CCOEFF_NORMED)
    return float(1.0 - np.nanmax(r))


def _shrink(box: np.ndarray, hf: float, wf: float, off: float = 0.02) -> np.ndarray:
    """HOG window -> person box (centred, ``off`` of the window height lower)."""
    b = np.asarray(box, float)
    cu, cv = (b[..., 0] + b[..., 2]) / 2, (b[..., 1] + b[..., 3]) / 2 + off * (b[..., 3] - b[..., 1])
    w, h = (b[..., 2] - b[..., 0]) * wf, (b[..., 3] - b[..., 1]) * hf
    return np.stack([cu - w / 2, cv - h / 2, cu + w / 2, cv + h / 2], axis=-1)


def _detect_scaled(img: np.ndarray, s: float, cfg: PersonConfig, min_h: float = 0.0,
                   max_h: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """HOG on ``img`` resized by ``s``; boxes back in ``img`` pixels; window heights in img pixels."""
    if s != 1.0:
        H, W = img.shape[:2]
        img = cv2.resize(img, (max(int(round(W * s)), 8), max(int(round(H * s)), 8)),
                         interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    b, sc = detect_people(img, scale_step=cfg.scale_step, hit_threshold=cfg.hit_threshold,
                          min_height=min_h * s, max_height=max_h * s)
    return b / s, sc


def _roi_search(frame: np.ndarray, pb: np.ndarray, cfg: PersonConfig) -> tuple[np.ndarray, float] | None:
    """HOG in a window around the expected HOG window ``pb (4,)`` of one frame, at its scale: the
    detection (HOG window box (4,), score) nearest ``pb`` whose centre lies within ``roi_max_offset`` of
    its height of ``pb``'s, or None.

    *Nearest*, not strongest: the cost is the centre distance over the height plus |log| of the height
    ratio (the pairing cost of :func:`_link`), the SVM score only breaks near-ties (``roi_score_weight``
    per unit). Someone else inside the window — a person standing further back, seen in the window
    because the camera pans, or a passer-by — may well score higher than the target (stress w26: a
    standing person 0.3 heights to the side scored 2.4 against the walker's 0.7, the track took her and
    followed her for 60 frames); the target is where she was predicted to be.
    """
    H, W = frame.shape[:2]
    h, w = pb[3] - pb[1], pb[2] - pb[0]
    if not np.isfinite(pb).all() or h < 8:
        return None
    cu, cv = (pb[0] + pb[2]) / 2, (pb[1] + pb[3]) / 2
    u0, u1 = int(max(0, cu - 1.1 * w - 8)), int(min(W, cu + 1.1 * w + 8))
    v0, v1 = int(max(0, cv - 0.75 * h - 8)), int(min(H, cv + 0.75 * h + 8))
    if u1 - u0 < 16 or v1 - v0 < 16:
        return None
    crop = frame[v0:v1, u0:u1]
    # the window at the prior's height should be ~1.6 x WIN_H in the searched copy
    s = min(3.0, 1.6 * WIN_H / max(h, 1.0))
    b, sc = _detect_scaled(crop, s, cfg, min_h=0.8 * h, max_h=1.25 * h)
    if len(b) == 0:
        return None
    b = b + [u0, v0, u0, v0]
    c = np.c_[(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2]
    d = np.hypot(c[:, 0] - cu, c[:, 1] - cv) / h
    ok = d < cfg.roi_max_offset
    if not ok.any():
        return None
    cost = d + np.abs(np.log(np.maximum(b[:, 3] - b[:, 1], 1e-9) / h)) - cfg.roi_score_weight * sc
    i = int(np.argmin(np.where(ok, cost, np.inf)))
    return b[i], float(sc[i])


def person_histogram(frame: np.ndarray, window: np.ndarray, cfg: PersonConfig) -> np.ndarray:
    """Hue–saturation histogram (12 × 6 bins, sums to 1) of the inside of a HOG window's person box (the
    middle 60 % of its width, 10–90 % of its height: mostly clothing, little background), float32."""
    b = _shrink(np.asarray(window, float), cfg.height_factor, cfg.width_factor, cfg.centre_offset)
    H, W = frame.shape[:2]
    w, h = b[2] - b[0], b[3] - b[1]
    x0, x1 = int(max(0, b[0] + 0.2 * w)), int(min(W, b[2] - 0.2 * w))
    y0, y1 = int(max(0, b[1] + 0.1 * h)), int(min(H, b[3] - 0.1 * h))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return np.full((12, 6), 1.0 / 72, np.float32)
    hsv = cv2.cvtColor(np.ascontiguousarray(frame[y0:y1, x0:x1]), cv2.COLOR_BGR2HSV)
    hist = cv2.calcHist([hsv], [0, 1], None, [12, 6], [0, 180, 0, 256])
    return (hist / max(float(hist.sum()), 1e-9)).astype(np.float32)


def _bhattacharyya(a: np.ndarray, b: np.ndarray) -> float:
    """Bhattacharyya distance of two histograms summing to 1, in [0, 1]."""
    return float(cv2.compareHist(np.asarray(a, np.float32), np.asarray(b, np.float32), cv2.HISTCMP_BHATTACHARYYA))


#: largest height ratio of two sightings joined as one person (1 / the linking's 0.75; three steps of HOG's 1.1 pyramid)
_MAX_LINK_RATIO = 4.0 / 3.0


def _link(dets: list[tuple[np.ndarray, np.ndarray]], frames_idx: np.ndarray, max_skip: int,
          hists: list[list[np.ndarray]] | None = None, appearance_weight: float = 0.0) -> list[dict]:
    """Linking of per-search detections (boxes are HOG windows) into tracks: each track's centre is
    predicted at constant velocity from its last two sightings, and the (detection, track) pairs of a
    search are assigned cheapest first (so a walker crossing a standing person keeps her own track).

    ``hists`` (optional): per search, the colour histogram of each detection (:func:`person_histogram`).
    The pairing cost then adds ``appearance_weight`` × the Bhattacharyya distance between the detection's
    histogram and the mean of the track's: clothing persists where positions alone are ambiguous (two
    walkers crossing while the camera pans: stress w43, where the passer-by's predicted box landed on the
    target and the two tracks swapped people).
    """
    tracks: list[dict] = []
    use_app = hists is not None and appearance_weight > 0
    for k, (boxes, scores) in enumerate(dets):
        fk = float(frames_idx[k])
        pairs = []
        for i, b in enumerate(boxes):
            c = np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2])
            h = b[3] - b[1]
            for j, tr in enumerate(tracks):
                if k - tr["last"] > max_skip + 1:
                    continue
                lb = tr["boxes"][-1]
                lc = np.array([(lb[0] + lb[2]) / 2, (lb[1] + lb[3]) / 2])
                lh = lb[3] - lb[1]
                pc = lc
                if len(tr["k"]) >= 2:
                    f1, f0 = float(frames_idx[tr["k"][-1]]), float(frames_idx[tr["k"][-2]])
                    pb = tr["boxes"][-2]
                    vel = (lc - np.array([(pb[0] + pb[2]) / 2, (pb[1] + pb[3]) / 2])) / max(f1 - f0, 1.0)
                    pc = lc + vel * (fk - f1)
                ratio = h / max(lh, 1e-9)
                d_last = np.linalg.norm(c - lc) / max(lh, h)
                d = np.linalg.norm(c - pc) / max(lh, h)
                if 0.75 <= ratio <= 1.33 and min(d, d_last) < 0.6 * (k - tr["last"]) + 0.3:
                    cost = d + abs(np.log(ratio))
                    if use_app:
                        cost += appearance_weight * _bhattacharyya(tr["hist"], hists[k][i])
                    pairs.append((cost, -float(scores[i]), i, j))
        used_d: set[int] = set()
        used_t: set[int] = set()
        for _, _, i, j in sorted(pairs):
            if i in used_d or j in used_t:
                continue
            tr = tracks[j]
            tr["k"].append(k)
            tr["boxes"].append(boxes[i])
            tr["scores"].append(float(scores[i]))
            tr["last"] = k
            if use_app:
                n = len(tr["k"])
                tr["hist"] = ((n - 1) * tr["hist"] + hists[k][i]) / n
            used_d.add(i)
            used_t.add(j)
        for i in np.argsort(-scores):
            if int(i) not in used_d:
                tracks.append({"k": [k], "boxes": [boxes[i]], "scores": [float(scores[i])], "last": k,
                               "hist": hists[k][i].copy() if use_app else None})
    for tr in tracks:
        tr["frames"] = frames_idx[np.asarray(tr["k"], int)]
        tr["boxes"] = np.asarray(tr["boxes"], float)
        tr["scores"] = np.asarray(tr["scores"], float)
    return tracks


#: longest gap, seconds, between the target's first (last) whole-frame sighting and a track continuing her
#: (stress world continuations: 0.4-2 s; a person standing where she passed 20 s later is not her)
JOIN_MAX_GAP_S = 3.0
#: seconds of her sightings next to the gap that give her velocity across it
JOIN_VELOCITY_S = 2.0
#: growth of the place tolerance with the gap, box heights per second: her velocity, fitted to a few
#: jittering boxes, is uncertain, and the prediction's error grows with the time it is carried over
#: (stress w26: her continuation 2 s before lay 0.30 from the prediction, other people 0.47-0.90 at 0.4-2 s)
JOIN_SLACK_PER_S = 0.1
#: largest Bhattacharyya distance (0-1) of a continuation's clothing from hers (mean :func:`person_histogram`
#: of its sightings against hers near the gap; stress world: her own tracks 0.12-0.30, other people 0.50-0.72)
JOIN_MAX_COLOUR = 0.4


def join_continuations(cand: list[dict], target: int, cfg: PersonConfig, frames: np.ndarray,
                       bg: np.ndarray | None = None, fps: float = 25.0) -> tuple[list[dict], int, int]:
    """Join to the target the candidate tracks that continue her before her first or after her last
    whole-frame sighting.

    :func:`_link` pairs sightings only across at most ``max_skip`` missed searches; a rendered or unusual
    walker is missed by the whole-frame searches for a second or two, and her sightings then form two
    tracks, of which the target is one (stress w26: her sightings at frames 0 and 10 a track of their
    own, the target's from 60, so no box before frame 30 and no key posture found there). A candidate
    track entirely before the target's first sighting (or after her last) is her when all of these hold:

    1. **gap**: its sighting nearest in time is at most :data:`JOIN_MAX_GAP_S` seconds (``fps``) from hers;
    2. **place**: that sighting's centre lies within ``join_max_offset`` + :data:`JOIN_SLACK_PER_S` × the
       gap in seconds of the larger person box's height of where she would be then: her end sighting
       carried across the gap at her own velocity (a line fitted to her centres within
       :data:`JOIN_VELOCITY_S` of the end), both in the **background's frame** (image position less
       ``bg``, the camera's accumulated image motion), so that a person standing where she passed is not
       her, whether the camera follows her or stands still (stress world, every walking scene with a
       candidate before or after the target: her continuations 0.06-0.30 from the prediction at gaps of
       0.4-2 s, other people 0.47-0.90);
    3. **height**: the two heights agree as the linking requires (ratio at most 4/3, three steps of HOG's
       pyramid). Joined without it (ratios 0.62-1.61: HOG's window on her legs or her upper body), the
       joined boxes set a wrong template scale and every scene so joined got worse end to end (test w01,
       w21, w27: +48, +131, +17 mm; train w38: +24 mm);
    4. **articulation**: one of its sightings articulates (:func:`articulation` at least
       ``articulation_min``, the test the target's choice and the follow step use; stress world: the
       continuations joined 0.31-0.56 at their most articulated sighting, w37's toward walker 0.18 (refused;
       joined last session, 109.6 -> 110.3 mm), golfer g17's later sightings 0.09, other people 0.05-0.38)
       — only when ``prefer_articulating`` and ``prefer_moving`` (the tracker follows a walker);
    5. **clothing**: the Bhattacharyya distance of its sightings' mean hue-saturation histogram
       (:func:`person_histogram`) from hers (her sightings within :data:`JOIN_VELOCITY_S` of the end) is at
       most :data:`JOIN_MAX_COLOUR` (stress world: her own tracks 0.12-0.30, other people 0.50-0.72).

    The nearest such track (by 2.) is joined first, repeatedly, in both directions.

    Parameters
    ----------
    cand : list of dict
        Candidate tracks of :func:`_link` (``frames``, ``boxes`` HOG windows, ``scores``).
    target : int
        Index of the target in ``cand``.
    cfg : PersonConfig
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
        The frames the tracks were found in (articulation and clothing).
    bg : ndarray of shape (T, 2), optional
        The background's position in the image, pixels: the cumulative sum of :func:`camera_motion`
        (None or zeros: a static camera).
    fps : float
        Frame rate of ``frames`` (the gap bound and the velocity window are in seconds).

    Returns
    -------
    (cand, target, n_joined)
        The candidates with the joined ones merged into the target (and removed), the target's new index
        and how many were joined.
    """
    if not fps or not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"join_continuations: fps must be a positive frame rate, got {fps!r}")
    T = len(frames)
    bgp = np.zeros((T, 2)) if bg is None else np.asarray(bg, float)
    if bgp.shape != (T, 2):
        raise ValueError(f"join_continuations: bg must be (T, 2) = ({T}, 2) background positions, got {bgp.shape}")
    max_gap = JOIN_MAX_GAP_S * fps
    vel_win = JOIN_VELOCITY_S * fps
    check_art = cfg.prefer_articulating and cfg.prefer_moving
    pbox = lambda b: _shrink(b, cfg.height_factor, cfg.width_factor, cfg.centre_offset)  # noqa: E731
    centre = lambda b: (b[..., :2] + b[..., 2:]) / 2  # noqa: E731

    def end_of(tr: dict, last: bool) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Her end frame, person box there, her background-frame centre there and velocity (px/frame),
        and the indices of her sightings within the velocity window."""
        f = np.asarray(tr["frames"], float)
        i_end = int(np.argmax(f) if last else np.argmin(f))
        near = np.flatnonzero(np.abs(f - f[i_end]) <= vel_win)
        c = centre(pbox(np.asarray(tr["boxes"], float)[near])) - bgp[f[near].astype(int)]
        vel = np.zeros(2)
        if len(near) >= 2 and np.ptp(f[near]) > 0:
            vel = np.polyfit(f[near], c, 1)[0]
        c_end = centre(pbox(np.asarray(tr["boxes"][i_end], float))) - bgp[int(f[i_end])]
        return int(f[i_end]), pbox(np.asarray(tr["boxes"][i_end], float)), c_end, vel, near

    def mean_hist(tr: dict, idx) -> np.ndarray:
        h = [person_histogram(frames[int(tr["frames"][i])], np.asarray(tr["boxes"][i], float), cfg) for i in idx]
        return np.mean(h, axis=0).astype(np.float32)

    tgt = dict(cand[target])
    others = [c for i, c in enumerate(cand) if i != target]
    joined_ids: set[int] = set()
    refused: set[int] = set()         # failed the image checks: not looked at again
    n_joined = 0
    while others:
        ends = {True: end_of(tgt, True), False: end_of(tgt, False)}
        f_first, f_last = ends[False][0], ends[True][0]
        geo = []
        for j, c in enumerate(others):
            if id(c) in refused:
                continue
            if c["frames"].max() < f_first:
                after = False
                k = int(np.argmax(c["frames"]))
            elif c["frames"].min() > f_last:
                after = True
                k = int(np.argmin(c["frames"]))
            else:
                continue
            f_end, b_end, c_end, vel, _ = ends[after]
            fc = int(c["frames"][k])
            if abs(fc - f_end) > max_gap:
                continue
            a = pbox(np.asarray(c["boxes"][k], float))
            ha, hb = a[3] - a[1], b_end[3] - b_end[1]
            h = max(ha, hb, 1e-9)
            if h / max(min(ha, hb), 1e-9) > _MAX_LINK_RATIO:
                continue
            pred = c_end + vel * (fc - f_end)
            d = float(np.linalg.norm(centre(a) - bgp[fc] - pred) / h)
            if d <= cfg.join_max_offset + JOIN_SLACK_PER_S * abs(fc - f_end) / fps:
                geo.append((d, j, after))
        best = -1
        for d, j, after in sorted(geo):
            c = others[j]
            ok = True
            if check_art:
                arts = [articulation(frames, int(f), pbox(np.asarray(bb, float)), cfg.articulation_gap)
                        for f, bb in zip(c["frames"], c["boxes"])]
                ok = bool(np.any(np.nan_to_num(arts, nan=0.0) >= cfg.articulation_min))
            if ok:
                near = ends[after][4]
                ok = _bhattacharyya(mean_hist(c, range(len(c["frames"]))), mean_hist(tgt, near)) <= JOIN_MAX_COLOUR
            if ok:
                best = j
                break
            refused.add(id(c))
        if best < 0:
            break
        c = others.pop(best)
        joined_ids.add(id(c))
        fr = np.r_[tgt["frames"], c["frames"]]
        order = np.argsort(fr, kind="stable")
        tgt = {**tgt, "frames": fr[order], "boxes": np.r_[tgt["boxes"], c["boxes"]][order],
               "scores": np.r_[tgt["scores"], c["scores"]][order],
               "k": list(np.asarray(list(tgt["k"]) + list(c["k"]))[order])}
        n_joined += 1
    if not n_joined:
        return list(cand), target, 0
    out = [tgt if i == target else c for i, c in enumerate(cand) if i == target or id(c) not in joined_ids]
    return out, next(i for i, c in enumerate(out) if c is tgt), n_joined


def _interp_boxes(frames: np.ndarray, boxes: np.ndarray, T: int, max_gap: int,
                  extend: int = 0) -> np.ndarray:
    """(T, 4): linear interpolation between known frames across gaps ≤ max_gap, constant for ``extend``
    frames past the ends, NaN elsewhere."""
    out = np.full((T, 4), np.nan)
    if len(frames) == 0:
        return out
    order = np.argsort(frames)
    f, b = np.asarray(frames)[order], np.asarray(boxes, float)[order]
    t = np.arange(T)
    for c in range(4):
        out[:, c] = np.interp(t, f, b[:, c])
    nxt = np.searchsorted(f, t, side="left")
    prv = np.clip(nxt - 1, 0, len(f) - 1)
    nx = np.clip(nxt, 0, len(f) - 1)
    inside = (t >= f[0]) & (t <= f[-1])
    gap = f[nx] - f[prv]
    exact = np.isin(t, f)
    ok = exact | (inside & (gap <= max_gap))
    ok |= (t < f[0]) & (f[0] - t <= extend)
    ok |= (t > f[-1]) & (t - f[-1] <= extend)
    out[~ok] = np.nan
    return out


def _median_filter(frames: np.ndarray, boxes: np.ndarray, window: int) -> np.ndarray:
    """Running median of the boxes over ``window`` neighbouring detections (centre, height, width)."""
    if window <= 1 or len(frames) < 3:
        return boxes
    c = np.c_[(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2,
              boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]]
    r = window // 2
    out = np.empty_like(c)
    for i in range(len(c)):
        lo, hi = max(0, i - r), min(len(c), i + r + 1)
        out[i] = np.median(c[lo:hi], axis=0)
    # keep the centre responsive (median of width/height only, centre: median of 3)
    for i in range(len(c)):
        lo, hi = max(0, i - 1), min(len(c), i + 2)
        out[i, :2] = np.median(c[lo:hi, :2], axis=0)
    return np.c_[out[:, 0] - out[:, 2] / 2, out[:, 1] - out[:, 3] / 2,
                 out[:, 0] + out[:, 2] / 2, out[:, 1] + out[:, 3] / 2]


def _foreground_boxes(frames: np.ndarray, work_w: int = 320) -> list[np.ndarray]:
    """Per frame, boxes (n, 4) of the foreground blobs of MOG2 (static camera), frame pixels."""
    T, H, W = frames.shape[:3]
    s = min(1.0, work_w / W)
    size = (max(int(W * s), 16), max(int(H * s), 16))
    mog = cv2.createBackgroundSubtractorMOG2(history=max(T, 50), varThreshold=25, detectShadows=True)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    out = []
    min_area = 0.002 * size[0] * size[1]
    for t in range(T):
        g = cv2.resize(frames[t], size, interpolation=cv2.INTER_AREA)
        m = mog.apply(g)
        m = (m == 255).astype(np.uint8)  # shadows (127) are not the person
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, kernel)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, kernel, iterations=2)
        n, _, stats, _ = cv2.connectedComponentsWithStats(m)
        bx = [np.array([x, y, x + w, y + h], float) / s for x, y, w, h, a in stats[1:] if a >= min_area]
        out.append(np.asarray(bx).reshape(-1, 4))
    return out


def resize_for_person(boxes: np.ndarray, target_px: float, lo: float = 0.2, hi: float = 3.0) -> float:
    """Scale that makes the median finite box height ``target_px`` (clipped to [lo, hi]; 1 without boxes)."""
    b = np.asarray(boxes, float)
    h = (b[:, 3] - b[:, 1])[np.isfinite(b).all(axis=1)]
    if len(h) == 0 or target_px <= 0:
        return 1.0
    return float(np.clip(target_px / np.median(h), lo, hi))


def track_person(frames: np.ndarray, config: PersonConfig | None = None,
                 hint: tuple[int, Sequence[float]] | None = None,
                 progress: Callable[[Iterable], Iterable] | None = None,
                 fps: float | None = None) -> PersonTrack:
    """The target person's box in every frame (see the module docstring for the steps).

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    config : PersonConfig, optional
    hint : (frame, (u0, v0, u1, v1)), optional
        The person to follow: the track whose box is nearest this box around this frame.
    progress : callable, optional
        Wraps an iterable (progress reporting).
    fps : float, optional
        Frame rate of ``frames`` (the join's gap bound is in seconds); None: 25 (the stress world's and
        the paper's).

    Returns
    -------
    PersonTrack
        ``success`` False (all-NaN boxes) when no person was found.
    """
    cfg = config or PersonConfig()
    fps = 25.0 if fps is None else float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"track_person: fps must be a positive frame rate, got {fps!r}")
    if not hasattr(frames, "iter_chunks"):  # a lazy array of a long clip stays lazy: frames are read one by one
        frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"track_person: frames must be (T, H, W, 3) uint8 BGR, got {frames.shape}")
    T, H, W = frames.shape[:3]
    wrap = progress or (lambda it: it)
    shift = camera_motion(frames)
    s320 = min(1.0, 320 / W)
    if cfg.static == "auto":
        step = np.hypot(shift[1:, 0], shift[1:, 1]) * s320
        drift = np.linalg.norm(np.cumsum(shift, axis=0), axis=1).max() * s320 if T > 1 else 0.0
        static = bool(T < 3 or (np.median(step) < cfg.static_shift_px and drift < cfg.static_drift_px))
    else:
        static = cfg.static == "yes"
    # 2. whole-frame searches
    every = max(cfg.full_every, int(np.ceil(T / max(cfg.max_full_searches, 1))))
    full_idx = np.unique(np.r_[np.arange(0, T, every), T - 1]).astype(int)
    s_full = cfg.full_height / H
    dets = []
    for t in wrap(full_idx):
        dets.append(_detect_scaled(frames[t], s_full, cfg))
    def hists_of(ds):
        return ([[person_histogram(frames[t], b, cfg) for b in d[0]] for t, d in zip(full_idx, ds)]
                if cfg.link_appearance > 0 else None)
    tracks = _link(dets, full_idx, cfg.max_skip, hists_of(dets), cfg.link_appearance)
    need = min(cfg.retry_min_searches, len(full_idx))
    if cfg.retry_threshold < cfg.hit_threshold and max((len(tr["frames"]) for tr in tracks), default=0) < need:
        # nobody seen often enough at the SVM's own threshold: search again with a lower one (and keep it
        # for the searches around the target)
        cfg = replace(cfg, hit_threshold=cfg.retry_threshold)
        dets = [_detect_scaled(frames[t], s_full, cfg) for t in wrap(full_idx)]
        tracks = _link(dets, full_idx, cfg.max_skip, hists_of(dets), cfg.link_appearance)
        retried = True
    else:
        retried = False
    cand = [tr for tr in tracks if len(tr["frames"]) >= min(cfg.min_track_detections, len(full_idx))]
    if not cand:
        cand = tracks
    N = len(cand)
    track_arr = np.full((N, T, 4), np.nan)
    for i, tr in enumerate(cand):
        track_arr[i, tr["frames"]] = _shrink(tr["boxes"], cfg.height_factor, cfg.width_factor, cfg.centre_offset)
    nan = np.full((T, 4), np.nan)
    if N == 0:
        return PersonTrack(nan, np.zeros(T, bool), np.zeros(T, int), np.full(T, np.nan), static, shift,
                           track_arr, -1, False, "no person found by the HOG detector in any searched frame",
                           full_idx, nan.copy())
    # 3. the target
    if hint is not None:
        hf, hb = int(hint[0]), np.asarray(hint[1], float)
        if hb.shape != (4,):
            raise ValueError(f"track_person: hint box must be (u0, v0, u1, v1), got {hint[1]!r}")
        best, best_cost = 0, np.inf
        for i, tr in enumerate(cand):
            k = int(np.argmin(np.abs(tr["frames"] - hf)))
            pb = _shrink(tr["boxes"][k], cfg.height_factor, cfg.width_factor, cfg.centre_offset)
            cost = np.linalg.norm((pb[:2] + pb[2:]) / 2 - (hb[:2] + hb[2:]) / 2) / max(hb[3] - hb[1], 1.0) \
                + abs(tr["frames"][k] - hf) / max(every, 1) * 0.5 - box_iou(pb, hb)
            if cost < best_cost:
                best, best_cost = i, cost
        target = best
    else:
        bg = np.cumsum(shift, axis=0)          # background position in the image

        def rank(i: int) -> tuple:
            tr_ = cand[i]
            n = len(tr_["frames"])
            if not cfg.prefer_moving or n < 2:
                return (n, tr_["scores"].sum())
            b = tr_["boxes"]
            c = (b[:, :2] + b[:, 2:]) / 2 - bg[tr_["frames"]]
            h = b[:, 3] - b[:, 1]
            # robust net motion: medians of the first and the last half of the sightings (a standing
            # person's track that once jumps onto a passer-by does not count as moving)
            a, z = slice(0, (n + 1) // 2), slice(n // 2, n)
            move = (np.linalg.norm(np.median(c[z], axis=0) - np.median(c[a], axis=0)) / np.median(h)
                    + abs(np.log(np.median(h[z]) / np.median(h[a]))))
            return (n * (0.25 + min(move, 1.0)), tr_["scores"].sum())
        if cfg.prefer_articulating and cfg.prefer_moving:
            # a walker changes shape; a standing person (the static distractors, passers-by waiting) or a
            # sign does not: count the detections that articulate, then the motion rank
            n_art = []
            for i in range(N):
                b = track_arr[i]
                fr_i = np.flatnonzero(np.isfinite(b).all(axis=1))
                a = np.array([articulation(frames, int(t), b[t], cfg.articulation_gap) for t in fr_i])
                n_art.append(int(np.sum(np.nan_to_num(a, nan=0.0) >= cfg.articulation_min)))
            target = int(max(range(N), key=lambda i: (n_art[i] + 0.25 * rank(i)[0], rank(i))))
        else:
            target = int(max(range(N), key=rank))
    n_joined = 0
    if cfg.join_max_offset > 0 and not cfg.hold:   # a golfer stays in place: her box is held anyway
        cand, target, n_joined = join_continuations(cand, target, cfg, frames,
                                                    None if static else np.cumsum(shift, axis=0), fps)
        if n_joined:
            N = len(cand)
            track_arr = np.full((N, T, 4), np.nan)
            for i, tr_i in enumerate(cand):
                track_arr[i, tr_i["frames"]] = _shrink(tr_i["boxes"], cfg.height_factor, cfg.width_factor,
                                                       cfg.centre_offset)
    tr = cand[target]
    # 4. around the target, at its scale
    prior = _interp_boxes(tr["frames"], tr["boxes"], T, max_gap=T, extend=every)
    det_f, det_b, det_s = list(tr["frames"]), list(tr["boxes"]), list(tr["scores"])
    known = set(int(f) for f in tr["frames"])
    step = max(cfg.roi_every, 1)
    whole_threshold = cfg.hit_threshold
    if not (static and cfg.foreground):
        # a moving camera has no foreground to fill the misses: a weaker response near her suffices
        cfg = replace(cfg, hit_threshold=min(cfg.hit_threshold, cfg.roi_threshold))
    roi_frames = [t for t in range(0, T, step) if np.isfinite(prior[t]).all() and t not in known]
    for t in wrap(roi_frames):
        hit = _roi_search(frames[t], prior[t], cfg)
        if hit is not None:
            det_f.append(t)
            det_b.append(hit[0])
            det_s.append(hit[1])
            known.add(t)
    # 4b. follow her on past the first / last sighting (the whole-frame searches miss a rendered or
    # unusual walker for seconds: the track then stops short), at constant velocity, until
    # follow_misses searches in a row find nobody
    if cfg.follow_misses > 0 and not cfg.hold:      # a golfer stays in place: nothing to follow
        for direction in (1, -1):
            if direction > 0:
                t_last, b_last = int(np.max(det_f)), np.asarray(det_b, float)[int(np.argmax(det_f))]
            else:
                t_last, b_last = int(np.min(det_f)), np.asarray(det_b, float)[int(np.argmin(det_f))]
            # velocity from the sightings within ~2 s before it (centre, pixels per frame)
            near = [(int(f), np.asarray(bb, float)) for f, bb in zip(det_f, det_b)
                    if 0 < (t_last - f) * direction <= 50]
            vel = np.zeros(2)
            if near:
                f0, b0 = min(near, key=lambda x: -abs(x[0] - t_last))
                c0 = (b0[:2] + b0[2:]) / 2
                c1 = (b_last[:2] + b_last[2:]) / 2
                vel = (c1 - c0) / (t_last - f0)
            # the predicted window's size: the median of her last sightings' (one HOG window may be a
            # pyramid step or two off her height, and the next search at that size would miss her)
            sizes = [np.r_[bb[2] - bb[0], bb[3] - bb[1]] for _, bb in sorted(near, key=lambda x: -abs(x[0] - t_last))[-4:]]
            sizes.append(np.r_[b_last[2] - b_last[0], b_last[3] - b_last[1]])
            misses, t = 0, t_last
            while misses < cfg.follow_misses:
                t += direction * step
                if t < 0 or t >= T:
                    break
                if t in known:
                    continue
                dt = t - t_last
                c_pred = (b_last[:2] + b_last[2:]) / 2 + vel * dt
                wh = np.median(np.asarray(sizes[-5:]), axis=0)
                pb = np.r_[c_pred - wh / 2, c_pred + wh / 2]
                hit = _roi_search(frames[t], pb, cfg)
                if hit is not None and cfg.prefer_articulating and cfg.prefer_moving:
                    # past the sightings nothing else vouches for her: the detection must be a walker's
                    # (a person standing near her path, seen there as the camera pans, does not articulate)
                    a = articulation(frames, t, _shrink(hit[0], cfg.height_factor, cfg.width_factor,
                                                        cfg.centre_offset), cfg.articulation_gap)
                    if np.isfinite(a) and a < cfg.articulation_min:
                        hit = None
                if hit is None:
                    misses += 1
                    continue
                misses = 0
                c_new = (hit[0][:2] + hit[0][2:]) / 2
                c_old = (b_last[:2] + b_last[2:]) / 2
                vel = 0.5 * vel + 0.5 * (c_new - c_old) / dt
                t_last, b_last = t, np.asarray(hit[0], float)
                sizes.append(np.r_[b_last[2] - b_last[0], b_last[3] - b_last[1]])
                det_f.append(t)
                det_b.append(hit[0])
                det_s.append(hit[1])
                known.add(t)
    order = np.argsort(det_f)
    det_f = np.asarray(det_f, int)[order]
    det_b = _shrink(np.asarray(det_b, float)[order], cfg.height_factor, cfg.width_factor, cfg.centre_offset)
    det_s = np.asarray(det_s, float)[order]
    source = np.zeros(T, int)
    source[det_f] = 1
    score = np.full(T, np.nan)
    score[det_f] = det_s
    # 5. foreground blobs fill a static camera's misses: chained from the nearest known box in time, in
    # both directions, so the fill follows a walker across the frame (a box held from a distant
    # sighting no longer overlaps her)
    if static and cfg.foreground:
        fg = _foreground_boxes(frames)
        fill = {}
        for direction in (1, -1):
            cur_t, cur_b = None, None
            known_b = {int(f): bb for f, bb in zip(det_f, det_b)}
            rng_t = range(T) if direction > 0 else range(T - 1, -1, -1)
            for t in rng_t:
                if t in known_b:
                    cur_t, cur_b = t, known_b[t]
                    continue
                if cur_b is None or abs(t - cur_t) > cfg.max_gap or len(fg[t]) == 0:
                    continue
                io = box_iou(fg[t], cur_b[None])
                j = int(np.argmax(io))
                hb = fg[t][j]
                if io[j] > 0.3 and 0.6 < (hb[3] - hb[1]) / (cur_b[3] - cur_b[1]) < 1.4:
                    fill.setdefault(t, hb)
                    cur_t, cur_b = t, hb
        if fill:
            extra_f = np.asarray(sorted(fill), int)
            extra_b = np.asarray([fill[t] for t in extra_f], float)
            source[extra_f] = 2
            det_f = np.r_[det_f, extra_f]
            det_b = np.r_[det_b, extra_b]
            order = np.argsort(det_f)
            det_f, det_b = det_f[order], det_b[order]
    raw = np.full((T, 4), np.nan)
    raw[det_f] = det_b
    det_b = _median_filter(det_f, det_b, cfg.median_window)
    if cfg.hold:
        boxes = np.broadcast_to(np.median(det_b, axis=0), (T, 4)).copy()
    else:
        boxes = _interp_boxes(det_f, det_b, T, max_gap=cfg.max_gap, extend=0)
    found = source > 0
    n_found = int(found.sum())
    msg = (f"target track {target} of {N}: detected in {n_found} of {T} frames "
           + (f"(joined with {n_joined} track{'s' if n_joined > 1 else ''} continuing her) " if n_joined else "")
           + (f"(HOG threshold lowered to {whole_threshold:g}) " if retried else "")
           + f"({'static' if static else 'moving'} camera), box on {int(np.isfinite(boxes).all(1).sum())}")
    return PersonTrack(boxes, found, source, score, static, shift, track_arr, target, True, msg, full_idx, raw)
