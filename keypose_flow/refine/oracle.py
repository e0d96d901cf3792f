"""Tracks and registrations made from a synthetic scene's ground truth, for experiments that isolate
the refiner from the detector, the linker and the registration (never used by a pipeline).

A ground-truth track keeps the scene's true key-posture frames, with the true root ground position
and heading perturbed by Gaussian noise, and α the mean of the motion model's training coefficients
plus noise (what a template of an average training subject would carry).

Headings and positions follow the motion model's conventions, which are what a detection (a template
of the model) reports: walking — the heading is the direction of travel (the mean root velocity over
about a cycle around the key frame; the hip line swings a few degrees around it); golf — the heading
and ground position are those at the address of the swing (the hips then turn by ±90° within the
swing while the model's heading stays put).
"""
from __future__ import annotations

import numpy as np

from ..artefacts import Track
from ..camera import normalize_homography

__all__ = ["track_from_groundtruth", "registration_from_groundtruth", "track_artefact"]


def track_artefact(frame: np.ndarray, ground_xy: np.ndarray, heading: np.ndarray, alpha: np.ndarray,
                   key: np.ndarray, frame_heading: np.ndarray | None = None,
                   message: str = "made from given detections") -> dict:
    """A complete ``track`` artefact (:class:`keypose_flow.artefacts.Track`) of given retained detections.

    Each detection is its own hypothesis (``hypothesis = 0..K-1``, none rejected) and the trajectory is
    the detections themselves.

    Parameters
    ----------
    frame : ndarray of shape (K,) int
    ground_xy : ndarray of shape (K, 2)
        Metres.
    heading : ndarray of shape (K,)
        Hip-line headings, radians.
    alpha : ndarray of shape (K, m)
    key : ndarray of shape (K,) int
    frame_heading : ndarray of shape (K,), optional
        Motion-model frame headings (what the initializer places the model with); default ``heading``.
    message : str

    Returns
    -------
    dict
    """
    frame = np.asarray(frame, np.int64)
    K = len(frame)
    xy = np.asarray(ground_xy, float).reshape(K, 2)
    head = np.asarray(heading, float).reshape(K)
    fh = head if frame_heading is None else np.asarray(frame_heading, float).reshape(K)
    al = np.asarray(alpha, float)
    al = al if al.ndim == 2 else al.reshape(K, -1)
    return Track(frame=frame, ground_xy=xy, heading=head, frame_heading=fh.copy(),
                 alpha=al, key=np.asarray(key, np.int64),
                 hypothesis=np.arange(K, dtype=np.int64), rejected=np.zeros(K, bool), traj_frame=frame.copy(),
                 traj_xy=xy.copy(), traj_heading=fh.copy(), score=0.0, success=K >= 2,
                 message=message).to_artefact()


def track_from_groundtruth(gt: dict, key_names, train_coeffs: np.ndarray,
                           rng: np.random.Generator | int = 0, position_noise: float = 0.1,
                           heading_noise: float = 0.2, alpha_noise: float = 0.5,
                           eigenvalues: np.ndarray | None = None, every: int = 1,
                           periodic: bool = True, half_cycle: int = 15) -> dict:
    """A ``track`` artefact from a scene's ground truth.

    Parameters
    ----------
    gt : dict
        The scene's ``groundtruth`` group: ``key_frames``, ``key_names``, ``root_pos``, ``heading``.
    key_names : sequence of str
        The motion model's key-posture names (a scene key missing from it maps to key 0).
    train_coeffs : ndarray of shape (S, m)
        Motion-model training coefficients.
    rng : numpy.random.Generator or int
    position_noise : float
        Standard deviation of the ground position noise, metres.
    heading_noise : float
        Standard deviation of the heading noise, radians.
    alpha_noise : float
        Standard deviation of the α noise, in units of sqrt(eigenvalue) (0: the training mean).
    eigenvalues : ndarray of shape (m,), optional
        Needed when ``alpha_noise > 0``.
    every : int
        Keep every n-th key posture (simulates missed detections).
    periodic : bool
        True for walking, False for golf (see the module doc).
    half_cycle : int
        Walking: frames each side over which the travel direction is measured.

    Returns
    -------
    dict
        A complete track artefact (:func:`track_artefact`): the heading is the motion model's frame
        heading (also ``heading``), each detection its own hypothesis, ``traj_*`` the retained detections.
    """
    rng = np.random.default_rng(rng)
    frames = np.asarray(gt["key_frames"], int)[::every]
    names = np.asarray(gt["key_names"]).astype(str).reshape(-1)
    names = names[::every] if len(names) == len(np.asarray(gt["key_frames"])) else names
    known = {str(n): i for i, n in enumerate(key_names)}
    key = np.array([known.get(str(n), 0) for n in names], int) if len(names) == len(frames) \
        else np.zeros(len(frames), int)
    K = len(frames)
    root = np.asarray(gt["root_pos"], float)[:, :2]
    T = len(root)
    if periodic:
        lo = np.clip(frames - half_cycle, 0, T - 1)
        hi = np.clip(frames + half_cycle, 0, T - 1)
        d = root[hi] - root[lo]
        true_head = np.arctan2(d[:, 1], d[:, 0])
        true_xy = root[frames]
    else:
        ph = np.array([known.get(str(n), 0) for n in names]) if len(names) == len(frames) else np.zeros(K)
        start = np.concatenate([[True], np.diff(ph) <= 0]) if K else np.zeros(0, bool)
        first = frames[np.maximum.accumulate(np.where(start, np.arange(K), 0))] if K else frames
        true_head = np.asarray(gt["heading"], float)[first]
        true_xy = root[first]
    xy = true_xy + rng.normal(0, position_noise, (K, 2))
    head = true_head + rng.normal(0, heading_noise, K)
    tc = np.asarray(train_coeffs, float)
    alpha = np.repeat(tc.mean(axis=0, keepdims=True), K, axis=0)
    if alpha_noise > 0:
        if eigenvalues is None:
            raise ValueError("track_from_groundtruth: alpha_noise > 0 needs the model's eigenvalues")
        alpha = alpha + rng.normal(0, alpha_noise, alpha.shape) * np.sqrt(np.asarray(eigenvalues, float))
    return track_artefact(frames, xy, head, alpha, key, message="from the scene's ground truth (oracle)")


def registration_from_groundtruth(gt: dict, static: bool) -> dict:
    """A ``registration`` artefact from the true ground homographies (``H_pair`` from consecutive
    ground homographies, i.e. the ground plane taken as the dominant plane)."""
    Hg = normalize_homography(np.asarray(gt["H_ground"], float))
    T = len(Hg)
    Hp = np.empty_like(Hg)
    Hp[0] = np.eye(3)
    for t in range(1, T):
        Hp[t] = normalize_homography(Hg[t] @ np.linalg.inv(Hg[t - 1]))
    return {"H_ground": Hg, "H_pair": Hp, "inliers": np.full(T, 1000), "valid": np.ones(T, bool),
            "static": bool(static)}
