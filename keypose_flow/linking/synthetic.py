"""Synthetic detection sets with ground truth, for testing and benchmarking the linkers.

A walker follows a straight or circular path; a camera follows it (panning and translating), so every
frame has its own ground homography. True key postures recur every ``period`` frames; a fraction is
missed; the detected ones get position noise, a 45°-quantised view angle (templates come in 45° views)
and an extra heading hypothesis (the neighbouring view) with a lower score; false positives are added
(anywhere in view, on the path at the wrong phase, or at the right place a few frames off) so that they
make up ``fp_fraction`` of the detections. As with the chamfer detector, nothing is detected on the first or
last frame (a spatio-temporal template needs frames t − 1 and t + 1): a key posture there counts as missed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Registration, Scene
from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.linking.common import Track, wrap_angle
from keypose_flow.registration.synthetic import walker_path

__all__ = ["DetectionSet", "synthetic_detections", "score_track"]


@dataclass
class DetectionSet:
    """Hypotheses plus what generated them.

    Attributes
    ----------
    hypotheses : dict
        The ``hypotheses`` artefact (frame, u, v, view_angle, score, key, alpha, height_px, …).
    H_ground : ndarray of shape (T, 3, 3)
    K : ndarray of shape (3, 3)
    fps : float
    key_frames : ndarray of shape (M,), int
        Frames of all true key postures.
    key_xy : ndarray of shape (M, 2)
    key_heading : ndarray of shape (M,)
    detected : ndarray of shape (M,), bool
        Which true key postures the "detector" found.
    truth : ndarray of shape (N,), int
        For each hypothesis, the index of the true key posture it comes from (-1: false positive).
    walker_xy : ndarray of shape (T, 2)
    walker_heading : ndarray of shape (T,)
    """

    hypotheses: dict
    H_ground: np.ndarray
    K: np.ndarray
    fps: float
    key_frames: np.ndarray
    key_xy: np.ndarray
    key_heading: np.ndarray
    detected: np.ndarray
    truth: np.ndarray
    walker_xy: np.ndarray
    walker_heading: np.ndarray

    def stage_inputs(self) -> dict:
        """The inputs of a ``linker/*`` stage: ``hypotheses``, ``registration`` (the known homographies)
        and a ``scene`` with this set's K and fps (and black 1×1 frames: the set has no images)."""
        T = int(self.H_ground.shape[0])
        scene = Scene(frames=np.zeros((T, 1, 1, 3), np.uint8), fps=float(self.fps), width=1, height=1,
                      K=np.asarray(self.K, float), ref_frame=0, H_ground_ref=np.asarray(self.H_ground[0], float),
                      static_camera=False, name="synthetic detections")
        return {"hypotheses": self.hypotheses,
                "registration": Registration.from_ground_homographies(self.H_ground).to_artefact(),
                "scene": scene.to_artefact()}


def synthetic_detections(kind: str = "straight", n_frames: int = 300, fps: float = 25.0, speed: float = 1.4,
                         period: float = 28.0, miss_fraction: float = 1 / 3, fp_fraction: float = 0.3,
                         pos_sigma: float = 0.08, rng: np.random.Generator | int = 0,
                         n_components: int = 5) -> DetectionSet:
    """Generate a detection set (see the module docstring).

    Parameters
    ----------
    kind : {"straight", "circle"}
    n_frames : int
    fps : float
    speed : float
        Walker speed, m/s.
    period : float
        Frames between true key postures (at ``fps``).
    miss_fraction : float
        One true key posture missed in every block of ``1 / miss_fraction`` consecutive ones (which one
        is random), so at most two consecutive misses when 1/3.
    fp_fraction : float
        False positives as a fraction of all detections.
    pos_sigma : float
        Ground position noise of true detections, metres.
    rng : numpy.random.Generator or int
    """
    rng = np.random.default_rng(rng)
    xy, hd = walker_path(kind, n_frames, fps, speed)
    W, Hh = 640, 480
    K = intrinsics(700.0, W, Hh)
    Hg, C = _following_camera(kind, xy, K)
    start = rng.uniform(0, period)
    kf = np.rint(np.arange(start, n_frames - 1, period)).astype(int)
    M = len(kf)
    detected = np.ones(M, bool)
    if miss_fraction > 0:
        # one miss in every block of round(1 / miss_fraction) consecutive key postures
        block = max(int(round(1 / miss_fraction)), 1)
        for b0 in range(0, M, block):
            detected[b0 + int(rng.integers(0, min(block, M - b0)))] = False
    rows = _true_rows(rng, kf, xy[kf], hd[kf], detected, C, n_frames, pos_sigma)   # also clears `detected`
    n_fp = int(round(fp_fraction / (1 - fp_fraction) * int(detected.sum())))
    rows += _false_rows(rng, n_fp, kf, xy, hd, Hg, C, (W, Hh), n_frames, period, pos_sigma)
    rows.sort(key=lambda r: r[0])
    arr = np.array(rows, float)
    frame = arr[:, 0].astype(int)
    uv = apply_homography(Hg[frame], arr[:, None, 1:3])[:, 0]
    N = len(frame)
    hyp = {"frame": frame, "u": uv[:, 0], "v": uv[:, 1], "scale": np.zeros(N, int),
           "height_px": np.full(N, 100.0), "view": np.zeros(N, int), "view_angle": arr[:, 3],
           "key": np.zeros(N, int), "score": arr[:, 4], "distance": 1.0 / arr[:, 4],
           "alpha": rng.normal(0, 1, (N, n_components)), "template": np.zeros(N, int),
           "n_frames": int(n_frames), "key_names": np.array(["left_front"])}
    return DetectionSet(hypotheses=hyp, H_ground=Hg, K=K, fps=fps, key_frames=kf, key_xy=xy[kf], key_heading=hd[kf],
                        detected=detected, truth=arr[:, 5].astype(int), walker_xy=xy, walker_heading=hd)


def _following_camera(kind: str, xy: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground homographies (T, 3, 3) and centres (T, 3) of a camera that follows the walker."""
    T = len(xy)
    Hg = np.zeros((T, 3, 3))
    C = np.zeros((T, 3))
    for i in range(T):
        eye = np.array([0.6 * xy[i, 0] - 2.0, 0.6 * xy[i, 1] - 8.0, 2.5]) if kind == "straight" else \
            np.array([0.3 * xy[i, 0], 0.3 * xy[i, 1] - 6.0, 2.5])
        R, t = look_at(eye, np.array([xy[i, 0], xy[i, 1], 0.8]))
        H = ground_homography(K, R, t)
        Hg[i] = H / H[2, 2]
        C[i] = eye
    return Hg, C


def _view_angle(C: np.ndarray, f: int, gx: float, gy: float, h: float) -> float:
    """The 45°-quantised view angle of a person at (gx, gy) with heading h seen from camera f."""
    az = np.arctan2(gy - C[f, 1], gx - C[f, 0])
    return wrap_angle(np.rint(wrap_angle(h - az) / (np.pi / 4)) * (np.pi / 4))


def _true_rows(rng, kf, kxy, khd, detected, C, n_frames, pos_sigma) -> list[tuple]:
    """(frame, x, y, view angle, score, truth) of the detected key postures, two heading hypotheses
    each; a key posture within a frame of either end is marked missed in ``detected``."""
    rows = []
    for m in np.flatnonzero(detected):
        f = int(kf[m] + rng.integers(-1, 2))
        if f < 1 or f > n_frames - 2:   # a spatio-temporal template needs frames t - 1 and t + 1
            detected[m] = False
            continue
        g = kxy[m] + rng.normal(0, pos_sigma, 2)
        phi = _view_angle(C, f, g[0], g[1], khd[m])
        s = rng.uniform(0.6, 1.0)
        rows.append((f, g[0], g[1], phi, s, m))
        # a second heading hypothesis: the neighbouring view, lower score
        rows.append((f, g[0], g[1], wrap_angle(phi + rng.choice([-1, 1]) * np.pi / 4), s * rng.uniform(0.6, 0.9), m))
    return rows


def _false_rows(rng, n_fp, kf, xy, hd, Hg, C, size, n_frames, period, pos_sigma) -> list[tuple]:
    """``n_fp`` false positives: anywhere in view, on the path mid-cycle, or a few frames off (in turn)."""
    W, Hh = size
    M = len(kf)
    rows = []
    for i in range(n_fp):
        kind_fp = i % 3
        if kind_fp == 0:    # anywhere in the camera's view on the ground
            f = int(rng.integers(0, n_frames))
            uv = np.array([rng.uniform(40, W - 40), rng.uniform(Hh * 0.45, Hh - 20)])
            g = apply_homography(np.linalg.inv(Hg[f]), uv[None])[0]
            h = rng.uniform(-np.pi, np.pi)
        elif kind_fp == 1:  # on the path at the wrong phase (mid-cycle)
            m = int(rng.integers(0, M))
            f = int(np.clip(kf[m] + period / 2 + rng.integers(-3, 4), 0, n_frames - 1))
            g = xy[f] + rng.normal(0, pos_sigma, 2)
            h = hd[f] + rng.choice([0.0, np.pi])
        else:               # the right place, a few frames off, a wrong view
            m = int(rng.integers(0, M))
            f = int(np.clip(kf[m] + rng.choice([-1, 1]) * rng.integers(6, 10), 0, n_frames - 1))
            g = xy[f] + rng.normal(0, 2 * pos_sigma, 2)
            h = hd[f] + rng.choice([-1, 1]) * np.pi / 2
        rows.append((f, g[0], g[1], _view_angle(C, f, g[0], g[1], h), rng.uniform(0.45, 0.95), -1))
    return rows


def score_track(track: Track, key_frames: np.ndarray, key_heading: np.ndarray, detected: np.ndarray,
                tol_frames: int = 2, tol_heading: float = np.pi / 4) -> dict:
    """Precision / recall of retained detections against true key postures (DESIGN.md protocol).

    A retained detection is correct if it lies within ``tol_frames`` of a true key posture (each true
    key posture matched at most once) and its heading is within ``tol_heading``.

    Returns
    -------
    dict with ``precision``, ``recall_detected`` (true key postures that were detected and retained),
    ``recall`` (over all true key postures), ``heading_ok`` (fraction of time-correct retained detections
    whose heading is within tolerance), ``max_heading_err_deg``, ``n_retained``.
    """
    key_frames = np.asarray(key_frames, int)
    used = np.zeros(len(key_frames), bool)
    time_ok = np.zeros(len(track.frame), bool)
    head_err = np.full(len(track.frame), np.nan)
    for i, f in enumerate(track.frame):
        d = np.abs(key_frames - f)
        d = np.where(used, 10**9, d)
        j = int(np.argmin(d)) if len(d) else -1
        if j >= 0 and d[j] <= tol_frames:
            used[j] = True
            time_ok[i] = True
            head_err[i] = abs(float(wrap_angle(track.heading[i] - key_heading[j])))
    correct = time_ok & (head_err <= tol_heading)
    n = max(len(track.frame), 1)
    return {"precision": float(correct.sum() / n),
            "recall_detected": float((used & detected).sum() / max(detected.sum(), 1)),
            "recall": float(used.sum() / max(len(key_frames), 1)),
            "heading_ok": float(np.mean(head_err[time_ok] <= tol_heading)) if time_ok.any() else 0.0,
            "max_heading_err_deg": float(np.rad2deg(np.nanmax(head_err))) if time_ok.any() else float("nan"),
            "n_retained": int(len(track.frame))}
