"""Shared pieces of the linkers: ground positions and world headings of hypotheses, the track result.

A hypothesis stands at pixel (u, v) of frame f (the ground point under the root); its ground position is
``H_ground[f]^-1 (u, v, 1)``. Its view angle φ = heading − azimuth of the ray from the camera centre to the
person (docs/ARCHITECTURE.md), so the world heading is φ + azimuth, with the camera centre recovered from
``H_ground[f]`` and ``K`` (:func:`keypose_flow.registration.camera_center_from_ground_homography`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.camera import apply_homography
from keypose_flow.registration.geometry import camera_center_from_ground_homography

__all__ = ["wrap_angle", "ground_positions", "world_headings", "Track", "interpolate_trajectory",
           "check_hypotheses"]

_REQUIRED = ("frame", "u", "v", "view_angle", "score")


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles (radians) wrapped to (−π, π]."""
    a = np.asarray(a, float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def check_hypotheses(hyp: dict, n_frames: int, where: str) -> int:
    """Validate a hypotheses artefact; returns N. Raises with the fix when a field is missing."""
    missing = [k for k in _REQUIRED if k not in hyp]
    if missing:
        raise ValueError(f"{where}: hypotheses lack {missing}; connect the output of a detector/* stage "
                         "(docs/ARCHITECTURE.md, 'hypotheses')")
    f = np.asarray(hyp["frame"])
    if f.size and (f.min() < 0 or f.max() >= n_frames):
        raise ValueError(f"{where}: hypothesis frames span {f.min()}..{f.max()} but the registration has "
                         f"{n_frames} frames; use the registration of the same scene")
    return int(f.size)


def ground_positions(frame: np.ndarray, uv: np.ndarray, H_ground: np.ndarray) -> np.ndarray:
    """Ground positions (N, 2), metres, of pixels ``uv`` (N, 2) in frames ``frame`` (N,)."""
    frame = np.asarray(frame, int)
    Hinv = np.linalg.inv(np.asarray(H_ground, float)[frame])
    return apply_homography(Hinv, np.asarray(uv, float)[:, None, :])[:, 0]


def world_headings(frame: np.ndarray, ground_xy: np.ndarray, view_angle: np.ndarray,
                   H_ground: np.ndarray, K: np.ndarray) -> np.ndarray:
    """World headings (N,), radians: view angle plus the azimuth of the ray camera -> person.

    Parameters
    ----------
    frame : ndarray of shape (N,), int
    ground_xy : ndarray of shape (N, 2), metres
    view_angle : ndarray of shape (N,), radians
    H_ground : ndarray of shape (T, 3, 3)
    K : ndarray of shape (3, 3) or (T, 3, 3)
    """
    frame = np.asarray(frame, int)
    if len(frame) == 0:
        return np.zeros(0)
    used = np.unique(frame)
    Kf = np.asarray(K, float)
    Kf = Kf[used] if Kf.ndim == 3 else Kf
    C = camera_center_from_ground_homography(np.asarray(H_ground, float)[used], Kf)
    Cxy = C[np.searchsorted(used, frame), :2]
    d = np.asarray(ground_xy, float) - Cxy
    return wrap_angle(np.asarray(view_angle, float) + np.arctan2(d[:, 1], d[:, 0]))


def interpolate_trajectory(frames: np.ndarray, xy: np.ndarray, heading: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame trajectory through retained detections (cubic Hermite, tangents from neighbours).

    Parameters
    ----------
    frames : ndarray of shape (K,), int, increasing
    xy : ndarray of shape (K, 2), metres
    heading : ndarray of shape (K,), radians

    Returns
    -------
    traj_frame : ndarray of shape (L,), every frame from the first to the last retained one
    traj_xy : ndarray of shape (L, 2)
    traj_heading : ndarray of shape (L,)
        Interpolated on the unwrapped headings, then wrapped.
    """
    frames = np.asarray(frames, int)
    xy = np.asarray(xy, float)
    if len(frames) == 0:
        return np.zeros(0, int), np.zeros((0, 2)), np.zeros(0)
    if len(frames) == 1:
        return frames.copy(), xy.copy(), np.asarray(heading, float).copy()
    tf = np.arange(frames[0], frames[-1] + 1)
    ft = frames.astype(float)
    # Catmull-Rom style tangents (metres per frame), one-sided at the ends
    m = np.gradient(xy, ft, axis=0)
    k = np.clip(np.searchsorted(ft, tf, side="right") - 1, 0, len(ft) - 2)
    h = ft[k + 1] - ft[k]
    s = (tf - ft[k]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    out = (h00[:, None] * xy[k] + (h10 * h)[:, None] * m[k] + h01[:, None] * xy[k + 1]
           + (h11 * h)[:, None] * m[k + 1])
    hd = np.unwrap(np.asarray(heading, float))
    return tf, out, wrap_angle(np.interp(tf, ft, hd))


@dataclass
class Track:
    """Retained detections and the trajectory (the ``track`` artefact of docs/ARCHITECTURE.md).

    Attributes
    ----------
    hypothesis : ndarray of shape (K,), int
        Index of each retained detection in the hypotheses.
    frame : ndarray of shape (K,), int
    ground_xy : ndarray of shape (K, 2), metres
    heading : ndarray of shape (K,), radians
    alpha : ndarray of shape (K, m)
    key : ndarray of shape (K,), int
    rejected : ndarray of shape (N,), bool
    score : float
        The linker's objective of the retained path.
    success : bool
        False when nothing could be linked (fewer than two detections).
    message : str
    params : object, optional
        The constants the linker's final pass used (``ViterbiParams`` for ``link_viterbi``), so that a
        rival path can be scored on the same scale; not part of the artefact.
    n_frames, b_ref : int, float
        ``link_viterbi``: the frames of the video and the emission's reference score of that pass (not
        part of the artefact either).
    """

    hypothesis: np.ndarray
    frame: np.ndarray
    ground_xy: np.ndarray
    heading: np.ndarray
    alpha: np.ndarray
    key: np.ndarray
    rejected: np.ndarray
    score: float = 0.0
    success: bool = True
    message: str = ""
    params: object = None
    n_frames: int = 0
    b_ref: float = 0.0

    @classmethod
    def from_selection(cls, sel: np.ndarray, heading: np.ndarray, hyp: dict, ground_xy: np.ndarray,
                       score: float, message: str = "") -> "Track":
        """Build from selected hypothesis indices (sorted by frame) and their chosen headings."""
        sel = np.asarray(sel, int)
        n = len(np.asarray(hyp["frame"]))
        order = np.argsort(np.asarray(hyp["frame"])[sel], kind="stable")
        sel, heading = sel[order], np.asarray(heading, float)[order]
        alpha = np.asarray(hyp.get("alpha", np.zeros((n, 0))), float)
        if alpha.ndim == 1:
            alpha = alpha[:, None]
        key = np.asarray(hyp.get("key", np.zeros(n, int)), int)
        rejected = np.ones(n, bool)
        rejected[sel] = False
        return cls(hypothesis=sel, frame=np.asarray(hyp["frame"], int)[sel], ground_xy=ground_xy[sel],
                   heading=wrap_angle(heading), alpha=alpha[sel], key=key[sel], rejected=rejected,
                   score=float(score), success=len(sel) >= 2, message=message)

    def to_artefact(self, trajectory: tuple | None = None) -> dict:
        """The ``track`` artefact; ``trajectory`` defaults to :func:`interpolate_trajectory`."""
        tf, txy, th = trajectory if trajectory is not None else interpolate_trajectory(
            self.frame, self.ground_xy, self.heading)
        return {"frame": self.frame.astype(np.int64), "ground_xy": self.ground_xy, "heading": self.heading,
                "alpha": self.alpha, "key": self.key.astype(np.int64),
                "hypothesis": self.hypothesis.astype(np.int64), "rejected": self.rejected,
                "traj_frame": np.asarray(tf, np.int64), "traj_xy": np.asarray(txy, float),
                "traj_heading": np.asarray(th, float), "score": self.score, "success": bool(self.success),
                "message": self.message}
