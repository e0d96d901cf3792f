"""Chained ground-plane registration of a moving camera, and the static case.

Every frame t gets ``H_ground[t]`` (ground -> pixels of t). Starting from the reference frame, whose
ground homography is given, the chain runs forwards to the last frame and backwards to the first.
Frame t is registered by pooling ground-point <-> pixel correspondences from

* the most recent keyframes (their ground features carry fixed ground coordinates, so matching against
  them does not accumulate drift), and
* the previous registered frame (which keeps the chain alive when the keyframes drift out of view),

and fitting, with RANSAC, the homography that corrects the prediction ``H_ground[prev]``. A frame with
too few inliers is refused (``valid[t] = False``) and later bridged by interpolating its neighbours;
the chain continues from the last valid frame. When the newest keyframe's overlap with the current frame
falls below a fraction of what it was, the current frame becomes a keyframe.

Only features on the ground are used for ``H_ground``: below the horizon implied by the predicted
``H_ground`` (with a margin) and outside person boxes. ``H_pair[t]`` (pixels of t-1 -> t) is the
dominant homography of all background features (outside person boxes), for the background builder.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

from keypose_flow.lazy import cv2
import numpy as np

from keypose_flow.camera import apply_homography, normalize_homography
from keypose_flow.params import param
from keypose_flow.registration.features import DETECTORS, FeatureExtractor, FeatureSet, person_boxes_mask
from keypose_flow.registration.geometry import (below_horizon_px, camera_from_ground_homography,
                                                height_parallax_px, interpolate_homographies)

__all__ = ["ChainParams", "RegistrationResult", "register_sequence", "static_registration"]

log = logging.getLogger(__name__)


@dataclass
class ChainParams:
    """Constants of the homography chain; the ``registration/homography_chain`` stage's parameters.

    ``model``: ``"pose"`` refits every ``H_ground[t]`` as ``K [r1 r2 t]`` of a camera with the scene's
    intrinsics (6 degrees of freedom: much less noise than a free homography when the ground is seen in
    a narrow band); ``"homography"`` keeps the free 8-degree-of-freedom fit (zoom lenses).
    ``matching``: ``"guided"`` warps each reference into the predicted view and tracks its ground
    features with pyramidal Lucas-Kanade (sub-pixel; descriptors only as a fallback for large motion);
    ``"descriptor"`` is nearest-neighbour descriptor matching with the ratio test.
    ``verify_height_m`` is a parallax test over the keyframe baseline: a keyframe point is *verified*
    once it fitted the ground at a frame (or an older keyframe) from which a point this high above the
    ground on the same keyframe ray would have been seen at least ``2 * ransac_px`` away
    (:func:`~keypose_flow.registration.geometry.height_parallax_px`). Near the horizon an off-plane
    object (the lower band of a wall) moves with the ground homography to within a pixel between
    neighbouring frames; only verified points carry the fit. By default person boxes only keep person
    features out of keyframes (``mask_tracks`` false): a wrong detection box then costs a few keyframe
    points, not a frame's correspondences, and points on a moving person are struck anyway.
    """

    detector: str = param("orb", "interest points", choices=DETECTORS)
    matching: str = param("guided", "guided (warp + Lucas-Kanade) or descriptor matching",
                          choices=("guided", "descriptor"))
    n_features: int = param(1000, "interest points per frame")
    ratio: float = param(0.8, "descriptor ratio test")
    ransac_px: float = param(1.0, "RANSAC inlier threshold, pixels")
    min_inliers: int = param(20, "fewer ground inliers: the frame is refused and bridged")
    n_keyframes: int = param(3, "keyframes matched besides the previous frame")
    keyframe_overlap: float = param(0.5, "new keyframe when the newest keeps less than this share of inliers")
    horizon_margin_px: float = param(15.0, "ground features lie this far below the horizon, pixels")
    person_margin: float = param(0.15, "person boxes grown by this fraction")
    max_prediction_px: float = param(150.0, "matches farther from their prediction are dropped, pixels "
                                            "(0: no gate)")
    fb_px: float = param(0.5, "forward-backward tracking tolerance, pixels")
    max_strikes: int = param(2, "keyframe points that were outliers more often are dropped")
    lk_window: int = param(15, "Lucas-Kanade window, pixels")
    lk_levels: int = param(1, "pyramid levels above full resolution for the guided tracking")
    model: str = param("pose", "H_ground per frame: calibrated camera pose or free homography",
                       choices=("pose", "homography"))
    mask_tracks: bool = param(False, "also drop tracked points inside a person box of the current frame")
    seed: int = param(0, "seed of OpenCV's RANSAC generator")
    verify_height_m: float = param(0.2, "parallax test: only keyframe points seen to follow the ground where "
                                        "a point this high (metres) would move 2*ransac_px carry the fit "
                                        "(0: all points)")
    min_verified: int = param(80, "fewer verified correspondences: all carry the fit")


@dataclass
class RegistrationResult:
    """Output of a registration (the ``registration`` artefact plus diagnostics).

    Attributes
    ----------
    H_ground : ndarray of shape (T, 3, 3)
        Ground (X, Y, 1) -> pixels of frame t, ``H[2, 2] = 1``.
    H_pair : ndarray of shape (T, 3, 3)
        Pixels of frame t-1 -> pixels of frame t (identity at t = 0).
    inliers : ndarray of shape (T,), int
        Pooled ground inliers of frame t (number of ground features at the reference frame).
    valid : ndarray of shape (T,), bool
        False where the estimate was refused and bridged by interpolation.
    pair_inliers : ndarray of shape (T,), int
        Inliers of ``H_pair[t]``.
    pair_valid : ndarray of shape (T,), bool
        False where ``H_pair[t]`` fell back to the ground-induced homography.
    keyframes : ndarray of shape (n,), int
        Frames used as keyframes.
    static : bool
    success : bool
        True when every frame was registered without bridging.
    message : str
    """

    H_ground: np.ndarray
    H_pair: np.ndarray
    inliers: np.ndarray
    valid: np.ndarray
    pair_inliers: np.ndarray
    pair_valid: np.ndarray
    keyframes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    static: bool = False
    success: bool = True
    message: str = ""

    def to_artefact(self) -> dict:
        """The ``registration`` artefact of docs/ARCHITECTURE.md (plus diagnostics arrays)."""
        return {"H_ground": self.H_ground, "H_pair": self.H_pair,
                "inliers": self.inliers.astype(np.int64), "valid": self.valid.astype(bool),
                "static": bool(self.static), "pair_inliers": self.pair_inliers.astype(np.int64),
                "pair_valid": self.pair_valid.astype(bool), "keyframes": self.keyframes.astype(np.int64),
                "success": bool(self.success), "message": self.message}


def static_registration(n_frames: int, H_ground_ref: np.ndarray) -> RegistrationResult:
    """One ground homography for every frame of a static camera; ``H_pair`` is the identity."""
    if n_frames < 1:
        raise ValueError("static_registration: n_frames must be >= 1")
    H = normalize_homography(np.asarray(H_ground_ref, float))
    T = int(n_frames)
    return RegistrationResult(H_ground=np.repeat(H[None], T, 0), H_pair=np.repeat(np.eye(3)[None], T, 0),
                              inliers=np.zeros(T, int), valid=np.ones(T, bool),
                              pair_inliers=np.zeros(T, int), pair_valid=np.ones(T, bool),
                              keyframes=np.zeros(0, int), static=True, success=True,
                              message="static camera: one homography for all frames")


@dataclass
class _Keyframe:
    frame: int
    grey: np.ndarray       # (H, W) uint8
    pts: np.ndarray        # (N, 2) pixels of the keyframe's ground features
    ground_xy: np.ndarray  # (N, 2) metres
    feats: FeatureSet      # the same features with descriptors (for the fallback matcher)
    n_first: int = -1      # inliers with the first frame registered against it
    strikes: np.ndarray | None = None  # (N,) times a tracked point was a RANSAC outlier
    verified: np.ndarray | None = None  # (N,) fitted the ground over a baseline that shows off-plane points

    def prune(self, max_strikes: int) -> None:
        """Drop points that were outliers too often (off the ground plane: walls, people, clutter)."""
        if self.strikes is None:
            return
        keep = self.strikes <= max_strikes
        if not keep.all():
            self.pts, self.ground_xy = self.pts[keep], self.ground_xy[keep]
            self.feats, self.strikes = self.feats.subset(keep), self.strikes[keep]
            if self.verified is not None:
                self.verified = self.verified[keep]


def _homography(src: np.ndarray, dst: np.ndarray, thr: float) -> tuple[np.ndarray | None, np.ndarray]:
    """RANSAC homography src -> dst; (None, all-False) when it fails."""
    n = len(src)
    if n < 4:
        return None, np.zeros(n, bool)
    H, mask = cv2.findHomography(src.astype(np.float64), dst.astype(np.float64), cv2.RANSAC, thr,
                                 maxIters=2000, confidence=0.995)
    if H is None or mask is None or not np.all(np.isfinite(H)):
        return None, np.zeros(n, bool)
    return H, mask.ravel().astype(bool)


def _track(src_grey: np.ndarray, dst_grey: np.ndarray, pts: np.ndarray, M: np.ndarray,
           fb_px: float, border: int = 12, window: int = 15, levels: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Track points of ``src_grey`` into ``dst_grey`` after warping the source by ``M`` (src -> dst).

    The source is first warped into the predicted view, so Lucas-Kanade only corrects a small residual
    and the appearance change of the ground (perspective) is undone; a forward-backward check rejects
    unreliable tracks.

    Returns
    -------
    uv : ndarray of shape (N, 2)
        Tracked pixels in ``dst_grey`` (NaN where the track failed).
    ok : ndarray of shape (N,), bool
    """
    H, W = dst_grey.shape
    p0 = apply_homography(M, pts.astype(float))
    ok = np.all(np.isfinite(p0), 1)
    ok &= (p0[:, 0] > border) & (p0[:, 0] < W - 1 - border) & (p0[:, 1] > border) & (p0[:, 1] < H - 1 - border)
    uv = np.full((len(pts), 2), np.nan)
    if ok.sum() < 4:
        return uv, np.zeros(len(pts), bool)
    warped = cv2.warpPerspective(src_grey, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    a = p0[ok].astype(np.float32).reshape(-1, 1, 2)
    lk = dict(winSize=(window, window), maxLevel=levels,
              criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01), flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    b, st, _ = cv2.calcOpticalFlowPyrLK(warped, dst_grey, a, a.copy(), **lk)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(dst_grey, warped, b, a.copy(), **lk)
    good = (st.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm((back - a).reshape(-1, 2), axis=1) < fb_px)
    idx = np.flatnonzero(ok)
    uv[idx[good]] = b.reshape(-1, 2)[good]
    ok[idx[~good]] = False
    return uv, ok


def _refine_pose(H0: np.ndarray, xy: np.ndarray, uv: np.ndarray, mask: np.ndarray, K: np.ndarray,
                 thr: float, schedule: tuple = (1.0, 1.0), use: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Refit a ground homography as a calibrated camera pose, ``H = K [r1 r2 t]`` (6 degrees of freedom
    instead of 8), by Levenberg-Marquardt on the inliers, re-selecting inliers after each fit with the
    thresholds ``schedule * thr``.

    ``use`` (N,) bool restricts the fit (not the inlier selection) to those correspondences.

    Returns the refined homography (3, 3) and the inlier mask (N,).
    """
    R, t, _, _ = camera_from_ground_homography(H0, K)
    rv, _ = cv2.Rodrigues(R)
    tv = t.reshape(3, 1).astype(np.float64)
    obj = np.concatenate([xy, np.zeros((len(xy), 1))], 1).astype(np.float64)
    img = uv.astype(np.float64)
    H = H0
    for f in schedule:
        fit = mask if use is None else mask & use
        if fit.sum() < 6:
            break
        rv, tv = cv2.solvePnPRefineLM(obj[fit], img[fit], K, None, rv, tv)
        Rm, _ = cv2.Rodrigues(rv)
        H = normalize_homography(K @ np.stack([Rm[:, 0], Rm[:, 1], tv.ravel()], 1))
        mask = np.linalg.norm(apply_homography(H, xy) - uv, axis=1) < f * thr
    return H, mask


def _in_boxes(uv: np.ndarray, boxes: np.ndarray, margin: float) -> np.ndarray:
    """True for points (N, 2) inside any of the boxes (n, 4), grown by ``margin``."""
    inside = np.zeros(len(uv), bool)
    for u0, v0, u1, v1 in np.asarray(boxes, float).reshape(-1, 4):
        du, dv = margin * (u1 - u0), margin * (v1 - v0)
        inside |= (uv[:, 0] >= u0 - du) & (uv[:, 0] <= u1 + du) & (uv[:, 1] >= v0 - dv) & (uv[:, 1] <= v1 + dv)
    return inside


def register_sequence(frames, K: np.ndarray, H_ground_ref: np.ndarray, ref_frame: int = 0,
                      boxes: list | None = None, params: ChainParams | None = None) -> RegistrationResult:
    """Register every frame's ground plane by a keyframe-anchored homography chain.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR, or a sequence of such images
    K : ndarray of shape (3, 3)
        Intrinsics, pixels.
    H_ground_ref : ndarray of shape (3, 3)
        Ground -> pixels of ``ref_frame``.
    ref_frame : int
        The frame whose ground homography is known; the chain runs both ways from it.
    boxes : list of length T of ndarray (n, 4), optional
        Person boxes ``(u0, v0, u1, v1)`` per frame, pixels; features inside are ignored.
    params : ChainParams, optional

    Returns
    -------
    RegistrationResult
        Failure is a value: refused frames have ``valid = False`` and ``success`` is False.
    """
    p = params or ChainParams()
    T = len(frames)
    if T == 0:
        raise ValueError("register_sequence: no frames")
    if not 0 <= ref_frame < T:
        raise ValueError(f"register_sequence: ref_frame {ref_frame} outside 0..{T - 1}")
    if boxes is not None and len(boxes) != T:
        raise ValueError(f"register_sequence: boxes must have one entry per frame ({T}); got {len(boxes)}")
    if p.model not in ("pose", "homography"):
        raise ValueError(f"register_sequence: model must be 'pose' or 'homography', got {p.model!r}")
    if p.matching not in ("guided", "descriptor"):
        raise ValueError(f"register_sequence: matching must be 'guided' or 'descriptor', got {p.matching!r}")
    chain = _Chain(frames, np.asarray(K, float), H_ground_ref, ref_frame, boxes, p)
    try:
        chain.run_pass(range(ref_frame + 1, T), +1)
        chain.cache.clear()
        chain.ahead.clear()
        chain.run_pass(range(ref_frame - 1, -1, -1), -1)
    finally:
        chain.close()
    return chain.result()


class _Chain:
    """The state of one registration: per-frame estimates, the frame cache, the keyframes made.

    Attributes
    ----------
    H_g, H_pair : ndarray of shape (T, 3, 3)
        Ground -> pixels of t; pixels of t-1 -> t.
    valid, pair_ok : ndarray of shape (T,) bool
    inl, pair_inl : ndarray of shape (T,) int
    keyframe_frames : list of int
    """

    def __init__(self, frames, K: np.ndarray, H_ground_ref: np.ndarray, ref_frame: int, boxes, p: ChainParams):
        T = len(frames)
        self.frames, self.K, self.ref_frame, self.boxes, self.p = frames, K, ref_frame, boxes, p
        cv2.setRNGSeed(int(p.seed))  # RANSAC: same inputs, same result
        self.ext = FeatureExtractor(p.detector, p.n_features, p.ratio)
        self.shape = np.asarray(frames[0]).shape[:2]
        self.H_g = np.repeat(np.eye(3)[None], T, 0)
        self.H_pair = np.repeat(np.eye(3)[None], T, 0)
        self.pair_inl = np.zeros(T, int)
        self.pair_ok = np.ones(T, bool)
        self.pair_ok[1:] = False
        self.valid = np.zeros(T, bool)
        self.inl = np.zeros(T, int)
        self.H_g[ref_frame] = normalize_homography(np.asarray(H_ground_ref, float))
        self.valid[ref_frame] = True
        self.cache: dict[int, tuple[np.ndarray, FeatureSet]] = {}
        #: frames computed ahead of the pass by worker threads (moved into ``cache`` when used)
        self.ahead: dict[int, tuple[np.ndarray, FeatureSet]] = {}
        self._pool = None
        self._extractors: dict[int, FeatureExtractor] = {}
        self.keyframe_frames: list[int] = [ref_frame]
        self.inl[ref_frame] = int(self.ground_subset(self.frame(ref_frame)[1], self.H_g[ref_frame]).sum())

    # -- frames and features ------------------------------------------------------------------------
    def box(self, t: int) -> np.ndarray:
        """Person boxes (n, 4) of frame t."""
        return np.zeros((0, 4)) if self.boxes is None else np.asarray(self.boxes[t], float).reshape(-1, 4)

    def frame(self, t: int) -> tuple[np.ndarray, FeatureSet]:
        """Grey image and background features of frame t (cached)."""
        if t not in self.cache:
            got = self.ahead.pop(t, None)
            self.cache[t] = got if got is not None else self._features(t, self.ext)
        return self.cache[t]

    def _features(self, t: int, ext: FeatureExtractor) -> tuple[np.ndarray, FeatureSet]:
        img = np.asarray(self.frames[t])
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        b = self.box(t)
        mask = person_boxes_mask(self.shape, b, self.p.person_margin) if len(b) else None
        return grey, ext.detect(grey, mask)

    def prefetch(self, frames: list[int], jobs: int) -> None:
        """Compute the features of ``frames`` (the pass's next ones) in ``jobs`` threads, ahead of use.

        Feature detection is deterministic and independent per frame (one extractor per thread; OpenCV
        releases the GIL), so the chain's result does not depend on ``jobs``; the tracking after it is
        sequential (each frame's prediction needs the previous estimate).
        """
        todo = [f for f in frames if f not in self.cache and f not in self.ahead]
        if jobs <= 1 or len(todo) < 2:
            return
        if self._pool is None:
            import threading
            from concurrent.futures import ThreadPoolExecutor
            self._pool = ThreadPoolExecutor(jobs, thread_name_prefix="registration-features")
            self._local = threading.local()

        def one(f: int):
            ext = getattr(self._local, "ext", None)
            if ext is None:
                ext = self._local.ext = FeatureExtractor(self.p.detector, self.p.n_features, self.p.ratio)
            return f, self._features(f, ext)

        for f, r in self._pool.map(one, todo):
            self.ahead[f] = r

    def close(self) -> None:
        """Stop the prefetch threads (idempotent)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self.ahead.clear()

    def ground_subset(self, fs: FeatureSet, H: np.ndarray) -> np.ndarray:
        """(N,) bool: features far enough below the horizon of ``H`` to lie on the ground."""
        if len(fs) == 0:
            return np.zeros(0, bool)
        return below_horizon_px(H, self.K, fs.pts) > self.p.horizon_margin_px

    def track(self, src_grey, dst_grey, pts, M, levels=None):
        p = self.p
        return _track(src_grey, dst_grey, pts, M, p.fb_px, window=p.lk_window,
                      levels=p.lk_levels if levels is None else levels)

    # -- keyframes ----------------------------------------------------------------------------------
    def make_keyframe(self, t: int, check: list | None = None) -> _Keyframe:
        """Keyframe of frame t; ``check``: older keyframes against which its points are validated."""
        p, H_g = self.p, self.H_g
        grey, fs = self.frame(t)
        sub = fs.subset(self.ground_subset(fs, H_g[t]))
        xy = apply_homography(np.linalg.inv(H_g[t]), sub.pts.astype(float))
        ok = np.all(np.isfinite(xy), axis=1)
        if len(self.box(t)):
            ok &= ~_in_boxes(sub.pts.astype(float), self.box(t), p.person_margin)
        # parallax test over the longest baseline available: a point that does not move with the
        # ground homography between an older keyframe and t is off the plane (box, wall, person)
        ver = np.zeros(len(sub), bool)
        for old in (check or [])[:1]:
            M = H_g[old.frame] @ np.linalg.inv(H_g[t])
            q, tr = self.track(grey, old.grey, sub.pts.astype(float), M)
            moved = np.linalg.norm(q - apply_homography(M, sub.pts.astype(float)), axis=1)
            ok &= ~(tr & (moved > p.ransac_px))
            if p.verify_height_m > 0:
                ver = tr & (moved <= p.ransac_px) & (height_parallax_px(
                    H_g[t], H_g[old.frame], self.K, xy, p.verify_height_m) >= 2 * p.ransac_px)
        sub = sub.subset(ok)
        return _Keyframe(t, grey, sub.pts.astype(float), xy[ok], sub, verified=ver[ok])

    def update_keyframes(self, kfs: list, refs: list, t: int, nb: int, prev: int, m, sid, pid) -> list:
        """After frame t registered: strike and prune off-plane points, mark verified ones, maybe add a
        keyframe (returns the new list) and drop cached frames no longer needed."""
        p = self.p
        for k, kf in enumerate(kfs):
            if kf.strikes is None:
                kf.strikes = np.zeros(len(kf.pts), int)
            if kf.verified is None:
                kf.verified = np.zeros(len(kf.pts), bool)
            sel = sid == k
            kf.strikes[pid[sel & ~m]] += 1
            if p.verify_height_m > 0 and np.any(sel & m):
                j = pid[sel & m]
                d = height_parallax_px(self.H_g[kf.frame], self.H_g[t], self.K, kf.ground_xy[j], p.verify_height_m)
                kf.verified[j[d >= 2 * p.ransac_px]] = True
            kf.prune(p.max_strikes)
        counts = np.bincount(sid[m], minlength=len(refs))[: len(kfs)]
        for k, kf in enumerate(kfs):
            if kf.n_first < 0:
                kf.n_first = int(counts[k])
        if counts[-1] < p.keyframe_overlap * max(kfs[-1].n_first, 1):
            kfs = [k for i, k in enumerate(kfs) if counts[i] >= p.min_inliers]
            kfs = kfs + [self.make_keyframe(t, check=kfs)]
            kfs = kfs[-p.n_keyframes:]
            self.keyframe_frames.append(t)
        keep_frames = {t, prev, nb}
        for f in list(self.cache):
            if f not in keep_frames:
                del self.cache[f]
        return kfs

    # -- one frame's ground homography --------------------------------------------------------------
    def correspondences(self, refs: list, grey_t: np.ndarray, fs_t: FeatureSet, H_pred: np.ndarray, t: int):
        """Ground (X, Y) <-> pixel of t pairs from every reference, with the reference index."""
        p = self.p
        xy, uv, sid, pid = [], [], [], []
        bt = self.box(t)
        for k, kf in enumerate(refs):
            if len(kf.pts) == 0:
                continue
            if p.matching == "guided":
                M = H_pred @ np.linalg.inv(self.H_g[kf.frame])
                q, ok = self.track(kf.grey, grey_t, kf.pts, M)
                ja = np.flatnonzero(ok)
                q = q[ok]
            else:
                sub = fs_t.subset(self.ground_subset(fs_t, H_pred))
                ja, jb = self.ext.match(kf.feats, sub)
                q = sub.pts[jb].astype(float)
            keep = (~_in_boxes(q, bt, p.person_margin) if (len(bt) and p.mask_tracks)
                    else np.ones(len(q), bool))
            xy.append(kf.ground_xy[ja[keep]]); uv.append(q[keep])
            sid.append(np.full(int(keep.sum()), k)); pid.append(ja[keep])
        if not xy:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int)
        return np.concatenate(xy), np.concatenate(uv), np.concatenate(sid), np.concatenate(pid)

    def estimate(self, refs: list, grey_t, fs_t, H_pred, t):
        """Correction ``C`` of the prediction (``H_ground[t] = C H_pred``) or None, the inlier mask and the
        correspondences' reference and point indices."""
        p = self.p
        xy, uv, sid, pid = self.correspondences(refs, grey_t, fs_t, H_pred, t)
        pred = apply_homography(H_pred, xy)
        ok = np.all(np.isfinite(pred), axis=1)
        if p.max_prediction_px > 0:
            ok &= np.linalg.norm(pred - uv, axis=1) < p.max_prediction_px
        # verified points (seen to follow the ground over a baseline that shows off-plane points)
        # carry the fit when there are enough of them; the others still count as inliers
        ver = np.zeros(len(xy), bool)
        for k, kf in enumerate(refs):
            if kf.verified is not None:
                sel = sid == k
                ver[sel] = kf.verified[pid[sel]]
        ver = ver[ok]
        use = ver if (p.verify_height_m > 0 and ver.sum() >= p.min_verified) else None
        fit = np.ones(int(ok.sum()), bool) if use is None else use
        C, m = _homography(pred[ok][fit], uv[ok][fit], p.ransac_px)
        if C is not None and use is not None:
            m = np.linalg.norm(apply_homography(C, pred[ok]) - uv[ok], axis=1) < p.ransac_px
        if p.model == "pose":
            C, m = self._pose_fit(C, m, H_pred, xy[ok], uv[ok], pred[ok], use, fit)
        return C, m, sid[ok], pid[ok]

    def _pose_fit(self, C, m, H_pred, xy, uv, pred, use, fit):
        """Refit as a calibrated camera pose from two hypotheses (the RANSAC inliers; the inliers of the
        prediction with a shrinking threshold); the one with the larger consensus wins."""
        p = self.p
        cands = []
        if C is not None and m.sum() >= 6:
            cands.append(_refine_pose(C @ H_pred, xy, uv, m, self.K, p.ransac_px, use=use))
        m0 = np.linalg.norm(pred - uv, axis=1) < 3 * p.ransac_px
        if m0.sum() >= 6:
            cands.append(_refine_pose(H_pred, xy, uv, m0, self.K, p.ransac_px,
                                      schedule=(3.0, 2.0, 1.5, 1.0), use=use))
        if cands:
            H, m = max(cands, key=lambda c: int((c[1] & fit).sum()))
            C = H @ np.linalg.inv(H_pred)
        return C, m

    def pair_homography(self, t: int, nb: int, prev: int, step: int) -> None:
        """``H_pair`` between t and its neighbour nb (all background features outside person boxes)."""
        p = self.p
        grey_t, _ = self.frame(t)
        grey_n, fs_n = self.frame(nb)
        b = max(t, nb)
        M0 = self.H_g[prev] @ np.linalg.inv(self.H_g[nb]) if self.valid[nb] else np.eye(3)
        guided = p.matching == "guided"
        q, ok = self.track(grey_n, grey_t, fs_n.pts, M0 if guided else np.eye(3),
                           levels=p.lk_levels + 1 if guided else 3)
        src, dst = fs_n.pts[ok].astype(float), q[ok]
        Hp, m = _homography(src, dst, p.ransac_px) if step == 1 else _homography(dst, src, p.ransac_px)
        self.pair_inl[b] = int(m.sum())
        if Hp is not None and m.sum() >= p.min_inliers:
            self.H_pair[b] = normalize_homography(Hp)
            self.pair_ok[b] = True

    def register_frame(self, t: int, kfs: list, prev: int, prev2: int | None):
        """Estimate ``H_ground[t]`` against the keyframes (then also the previous frame, then after a
        descriptor re-prediction). Returns ``(C, m, sid, pid, refs, H_pred)``."""
        p, H_g = self.p, self.H_g
        grey_t, fs_t = self.frame(t)
        # predict with constant velocity, correct against keyframes + previous
        H_pred = H_g[prev]
        if prev2 is not None and abs(prev - prev2) == 1 and abs(t - prev) == 1:
            H_pred = normalize_homography(H_g[prev] @ np.linalg.inv(H_g[prev2]) @ H_g[prev])
        refs = list(kfs)
        C, m, sid, pid = self.estimate(refs, grey_t, fs_t, H_pred, t)
        if (C is None or m.sum() < p.min_inliers) and prev not in {k.frame for k in kfs}:
            # the keyframes are out of view: the previous frame keeps the chain alive
            refs.append(self.make_keyframe(prev))
            C, m, sid, pid = self.estimate(refs, grey_t, fs_t, H_pred, t)
        if (C is None or m.sum() < p.min_inliers) and p.matching == "guided":
            # large unpredicted motion: coarse estimate by descriptors, then guided again
            sub = fs_t.subset(self.ground_subset(fs_t, H_g[prev]))
            ja, jb = self.ext.match(refs[-1].feats, sub)
            G, mm = _homography(apply_homography(H_g[prev], refs[-1].ground_xy[ja]),
                                sub.pts[jb].astype(float), 3 * p.ransac_px)
            if G is not None and mm.sum() >= p.min_inliers:
                H_pred = normalize_homography(G @ H_g[prev])
                C, m, sid, pid = self.estimate(refs, grey_t, fs_t, H_pred, t)
        return C, m, sid, pid, refs, H_pred

    def run_pass(self, order: range, step: int) -> None:
        """Register the frames of ``order`` one after the other, away from the reference frame."""
        p = self.p
        prev, prev2 = self.ref_frame, None
        kfs = [self.make_keyframe(self.ref_frame)]
        from keypose_flow.parallel import frame_jobs
        jobs = frame_jobs()
        block = 4 * jobs
        for i, t in enumerate(order):
            nb = t - step
            if jobs > 1 and t not in self.ahead and t not in self.cache:
                self.prefetch(list(order[i:i + block]), jobs)
            self.frame(t)
            self.frame(nb)
            self.pair_homography(t, nb, prev, step)
            C, m, sid, pid, refs, H_pred = self.register_frame(t, kfs, prev, prev2)
            n_in = int(m.sum())
            self.inl[t] = n_in
            if C is None or n_in < p.min_inliers:
                self.valid[t] = False
                self.H_g[t] = H_pred
                log.info("registration: frame %d refused (%d ground inliers < %d); bridged", t, n_in,
                         p.min_inliers)
                continue
            self.H_g[t] = normalize_homography(C @ H_pred)
            self.valid[t] = True
            prev2, prev = prev, t
            kfs = self.update_keyframes(kfs, refs, t, nb, prev, m, sid, pid)

    def result(self) -> RegistrationResult:
        """Bridge the refused frames, fall back for the failed pair homographies, and package."""
        T = len(self.valid)
        H_g, H_pair, valid = self.H_g, self.H_pair, self.valid
        n_bad = int((~valid).sum())
        if n_bad:
            H_g = interpolate_homographies(H_g, valid)
        # pair homographies that failed: fall back to the ground-induced homography
        for b in np.flatnonzero(~self.pair_ok):
            if b > 0:
                H_pair[b] = normalize_homography(H_g[b] @ np.linalg.inv(H_g[b - 1]))
        msg = (f"registered {T - n_bad}/{T} frames ({self.p.detector}, {self.p.matching}); "
               f"{n_bad} bridged; {len(self.keyframe_frames)} keyframes")
        log.info("registration: %s", msg)
        return RegistrationResult(H_ground=H_g, H_pair=H_pair, inliers=self.inl, valid=valid,
                                  pair_inliers=self.pair_inl, pair_valid=self.pair_ok,
                                  keyframes=np.array(sorted(self.keyframe_frames), int), static=False,
                                  success=n_bad == 0, message=msg)
