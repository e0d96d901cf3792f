"""Key-pose detection against ground truth: headings from view angles, recall among the top k.

A true key posture (frame f, key k, heading θ, root ground point g) is *found* when one of the
``top_k`` best hypotheses of a frame within ±``frame_tol`` frames (at 25 frames/s; scaled with the
video's fps) has key k, a heading within ``heading_tol`` of θ — the heading being φ plus the azimuth
of the ray from the frame's true camera centre to the hypothesis's ground point — and its ground
anchor within ``position_tol`` × its template height of the image of g. A hypothesis that matches no
true key posture in this sense is a false positive.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import apply_homography, ground_homography

__all__ = ["hypothesis_headings", "KeyPoseRecall", "keypose_recall", "wrap"]


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    w = np.mod(np.asarray(a, float) + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def hypothesis_headings(hyp: dict, K: np.ndarray, R: np.ndarray, t: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """World headings and ground points of hypotheses, from the frames' cameras.

    Parameters
    ----------
    hyp : dict
        Hypotheses artefact (``frame``, ``u``, ``v``, ``view_angle``).
    K, R, t : ndarray of shape (T, 3, 3), (T, 3, 3), (T, 3)
        Per-frame cameras (``x_cam = R X + t``).

    Returns
    -------
    heading : ndarray of shape (N,), radians
        φ + azimuth of the ray from the camera centre to the ground point.
    ground_xy : ndarray of shape (N, 2), metres
    """
    f = np.asarray(hyp["frame"], np.int64)
    if len(f) == 0:
        return np.zeros(0), np.zeros((0, 2))
    Hg = ground_homography(K[f], R[f], t[f])
    uv = np.stack([hyp["u"], hyp["v"]], axis=-1)[:, None, :]
    g = apply_homography(np.linalg.inv(Hg), uv)[:, 0]
    c = -np.einsum("nji,nj->ni", R[f], t[f])
    az = np.arctan2(g[:, 1] - c[:, 1], g[:, 0] - c[:, 0])
    return wrap(np.asarray(hyp["view_angle"], float) + az), g


@dataclass(frozen=True)
class KeyPoseRecall:
    """Recall of true key postures and false positives of a hypotheses set."""

    n_true: int
    n_found: int
    n_hypotheses: int
    n_false: int
    found: np.ndarray  # (n_true,) bool

    @property
    def recall(self) -> float:
        return self.n_found / self.n_true if self.n_true else float("nan")

    @property
    def fp_per_true(self) -> float:
        return self.n_false / self.n_true if self.n_true else float("nan")

    def as_dict(self) -> dict:
        return {"n_true": self.n_true, "n_found": self.n_found, "recall": self.recall,
                "n_hypotheses": self.n_hypotheses, "n_false": self.n_false,
                "fp_per_true": self.fp_per_true}


def keypose_recall(hyp: dict, gt: dict, fps: float, top_k: int = 5, frame_tol: float = 2.0,
                   heading_tol: float = np.pi / 4, position_tol: float = 0.5) -> KeyPoseRecall:
    """Score hypotheses against a scene's ground truth.

    Parameters
    ----------
    hyp : dict
        Hypotheses artefact.
    gt : dict
        The scene's ``groundtruth`` group: ``key_frames (K,)``, ``key_names (K,)``, ``heading (T,)``,
        ``root_pos (T, 3)``, ``K``, ``R``, ``t`` (per frame).
    fps : float
        Video frame rate; ``frame_tol`` is in frames at 25 frames/s.
    top_k : int
        Hypotheses considered per frame (best scores first).
    frame_tol, heading_tol, position_tol
        Frames at 25 fps, radians, fraction of the template height (pixels).

    Returns
    -------
    KeyPoseRecall
    """
    names = [str(n) for n in np.asarray(hyp["key_names"]).tolist()]
    tf = np.asarray(gt["key_frames"], np.int64)
    tk = np.array([names.index(str(n)) if str(n) in names else -1
                   for n in np.asarray(gt["key_names"]).tolist()], np.int64)
    f = np.asarray(hyp["frame"], np.int64)
    score = np.asarray(hyp["score"], float)
    order = np.lexsort((-score, f))
    rank = np.empty(len(f), np.int64)
    fs = f[order]
    rank[order] = np.arange(len(f)) - np.searchsorted(fs, fs, side="left")
    sel = np.flatnonzero(rank < top_k)
    h = {k: (np.asarray(v)[sel] if isinstance(v, np.ndarray) and v.ndim and len(v) == len(f) else v)
         for k, v in hyp.items()}
    Kc, Rc, tc = (np.asarray(gt[k], float) for k in ("K", "R", "t"))
    heading, _ = hypothesis_headings(h, Kc, Rc, tc)
    hf = np.asarray(h["frame"], np.int64)
    tol = frame_tol * fps / 25.0
    # true anchors: the root's ground point in every key frame
    root = np.asarray(gt["root_pos"], float)[tf]
    Hg = ground_homography(Kc[tf], Rc[tf], tc[tf])
    t_uv = apply_homography(Hg, root[:, None, :2])[:, 0]
    t_head = np.asarray(gt["heading"], float)[tf]
    ok = ((np.abs(hf[None, :] - tf[:, None]) <= tol)
          & (np.asarray(h["key"])[None, :] == tk[:, None])
          & (np.abs(wrap(heading[None, :] - t_head[:, None])) <= heading_tol)
          & (np.hypot(np.asarray(h["u"])[None, :] - t_uv[:, :1],
                      np.asarray(h["v"])[None, :] - t_uv[:, 1:]) <=
             position_tol * np.asarray(h["height_px"])[None, :]))
    found = ok.any(axis=1)
    false = ~ok.any(axis=0)
    return KeyPoseRecall(len(tf), int(found.sum()), len(hf), int(false.sum()), found)
