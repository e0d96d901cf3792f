"""The background's homography chain for the automatic calibration of a moving camera, over keyframes.

:func:`keyframe_chain` returns the same thing as :func:`keypose_flow.persons.pair_homographies`
(pixels of frame t-1 -> frame t, shape (T, 3, 3)), but each frame's homography is measured **against a
keyframe up to** ``hop`` **frames back** (corners of the keyframe followed by pyramidal Lucas–Kanade,
started from the chain's prediction), not against the previous frame, and the pairs are then derived
from the chained keyframe homographies.

Why: between neighbouring frames an object off the ground (a box, a wall, a standing person) moves with
the ground's homography to within RANSAC's pixel, so it is counted as an inlier and pulls the fit; and
frame-to-frame homographies chained over a clip add up their errors (on the stress world's w04, a camera
following the walker, the ground points of the frames 50 frames from the reference drifted 5.6 px
median, 15 px worst). Over a hop of several frames the off-plane points' parallax grows past the
threshold (the same reason the registration stage verifies its keyframe points over a baseline), and
there are ``hop`` times fewer links to accumulate error. The calibration's plane-based
self-calibration (``K^-1 H`` with orthonormal columns) and the per-frame cameras it stands the person up
with are only as good as this chain.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["keyframe_chain"]


def _grey(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    img = cv2.resize(frame, size, interpolation=cv2.INTER_AREA) if (frame.shape[1], frame.shape[0]) != size \
        else frame
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def _box_mask(shape: tuple[int, int], boxes: list[np.ndarray], s: float, grow: float) -> np.ndarray:
    mask = np.full(shape, 255, np.uint8)
    for b in boxes:
        if b is None or not np.isfinite(b).all():
            continue
        b = np.asarray(b, float) * s
        gw, gh = grow * (b[2] - b[0]), grow * (b[3] - b[1])
        mask[max(int(b[1] - gh), 0):max(int(b[3] + gh) + 1, 0), max(int(b[0] - gw), 0):max(int(b[2] + gw) + 1, 0)] = 0
    return mask


def keyframe_chain(frames: np.ndarray, boxes: np.ndarray | None = None, *, width: int = 320, hop: int = 15,
                   ransac_px: float = 1.0, max_corners: int = 600, min_inliers: int = 12,
                   person_grow: float = 0.15, seed: int = 0) -> np.ndarray:
    """Background homographies between consecutive frames, measured over keyframe hops.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) or (T, H, W)
        uint8 frames (BGR or grey).
    boxes : ndarray of shape (T, 4), optional
        The person's box per frame (u0, v0, u1, v1, pixels of ``frames``; NaN rows allowed). Corners inside
        it (grown by ``person_grow`` of its size) in the keyframe or the current frame are not used.
    width : int
        The frames are followed on grey copies this many pixels wide (never enlarged).
    hop : int
        Largest distance, frames, between a frame and the keyframe it is measured against; a frame becomes
        the next keyframe when it is ``hop`` frames from the current one or keeps fewer than half of the
        keyframe's inliers.
    ransac_px : float
        RANSAC threshold of ``cv2.findHomography``, pixels of the copy.
    max_corners : int
        Corners per keyframe (``cv2.goodFeaturesToTrack``).
    min_inliers : int
        Fewer inliers: the frame's homography is taken as its prediction (the previous frame's motion
        continued), or the identity at a keyframe.
    person_grow : float
    seed : int
        OpenCV's RNG is seeded with it before every RANSAC fit (``cv2.setRNGSeed``): its state is per
        thread and carries over from earlier calls, so without it the chain depended on what ran before.

    Returns
    -------
    ndarray of shape (T, 3, 3)
        ``H_pair[t]``: pixels of frame t-1 -> pixels of frame t (``[2, 2] = 1``); the identity at t = 0.
        The chain ``H_pair[t] @ ... @ H_pair[1]`` is the keyframe chain (drift only at keyframe links).

    Raises
    ------
    ValueError
        ``frames`` not (T, H, W[, 3]) or ``boxes`` not (T, 4).
    """
    frames = np.asarray(frames)
    if frames.ndim not in (3, 4) or len(frames) == 0:
        raise ValueError(f"keyframe_chain: frames must be (T, H, W[, 3]), got {frames.shape}")
    T, H, W = frames.shape[:3]
    if boxes is not None:
        boxes = np.asarray(boxes, float)
        if boxes.shape != (T, 4):
            raise ValueError(f"keyframe_chain: boxes must be ({T}, 4), got {boxes.shape}")
    if hop < 1:
        raise ValueError(f"keyframe_chain: hop must be >= 1, got {hop}")
    s = min(1.0, width / W)
    size = (max(int(round(W * s)), 16), max(int(round(H * s)), 16))
    S = np.array([[s, 0, 0.5 * s - 0.5], [0, s, 0.5 * s - 0.5], [0, 0, 1.0]])
    Si = np.linalg.inv(S)
    # C[t]: pixels of frame 0 -> frame t, on the copies
    C = np.repeat(np.eye(3)[None], T, axis=0)
    box = (lambda t: boxes[t]) if boxes is not None else (lambda t: None)
    greys: dict[int, np.ndarray] = {}

    def grey(t: int) -> np.ndarray:
        if t not in greys:
            greys[t] = _grey(frames[t], size)
            for k in [k for k in greys if k < t - hop - 1]:
                del greys[k]
        return greys[t]

    kf = 0
    kf_pts = None
    kf_inl = 0

    def corners(t: int) -> np.ndarray | None:
        p = cv2.goodFeaturesToTrack(grey(t), maxCorners=max_corners, qualityLevel=0.01, minDistance=5,
                                    mask=_box_mask(grey(t).shape, [box(t)], s, person_grow))
        return None if p is None or len(p) < min_inliers else p.reshape(-1, 2).astype(np.float32)

    kf_pts = corners(0)
    for t in range(1, T):
        # prediction: the previous frame's motion continued
        M_prev = C[t - 1] @ np.linalg.inv(C[t - 2]) if t >= 2 else np.eye(3)
        C_pred = M_prev @ C[t - 1]
        got = None
        if kf_pts is not None:
            H_pred = C_pred @ np.linalg.inv(C[kf])         # keyframe -> t
            q = cv2.perspectiveTransform(kf_pts[:, None, :].astype(np.float64), H_pred).reshape(-1, 2)
            q = q.astype(np.float32)
            nxt, st, _ = cv2.calcOpticalFlowPyrLK(grey(kf), grey(t), kf_pts.copy(), q.copy(), winSize=(21, 21),
                                                  maxLevel=3, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
            ok = (st.ravel() == 1) & np.isfinite(nxt).all(axis=1)
            if box(t) is not None and np.isfinite(box(t)).all():
                inside = _box_mask(grey(t).shape, [box(t)], s, person_grow)
                uv = np.clip(np.round(nxt).astype(int), 0, [size[0] - 1, size[1] - 1])
                ok &= inside[uv[:, 1], uv[:, 0]] > 0
            if ok.sum() >= min_inliers:
                cv2.setRNGSeed(int(seed))       # RANSAC: the same inputs give the same chain
                Hk, inl = cv2.findHomography(kf_pts[ok].astype(np.float64), nxt[ok].astype(np.float64),
                                             cv2.RANSAC, ransac_px, maxIters=2000, confidence=0.999)
                if Hk is not None and inl is not None and inl.sum() >= min_inliers and np.isfinite(Hk).all():
                    got = (Hk / Hk[2, 2], int(inl.sum()))
        if got is None:
            C[t] = C_pred / C_pred[2, 2]
            kf, kf_pts, kf_inl = t, corners(t), 0
            continue
        Hk, n_inl = got
        C[t] = Hk @ C[kf]
        C[t] /= C[t][2, 2]
        if t == kf + 1:
            kf_inl = n_inl
        if t - kf >= hop or n_inl < 0.5 * max(kf_inl, 1):
            kf, kf_pts, kf_inl = t, corners(t), 0
    out = np.repeat(np.eye(3)[None], T, axis=0)
    for t in range(1, T):
        P = Si @ C[t] @ np.linalg.inv(C[t - 1]) @ S
        out[t] = P / P[2, 2]
    return out
