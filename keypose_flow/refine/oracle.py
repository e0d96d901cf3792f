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

from ..camera import normalize_homography

__all__ = ["track_from_groundtruth", "registration_from_groundtruth"]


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
        ``frame``, ``ground_xy``, ``heading``, ``alpha``, ``key``, ``hypothesis`` (-1), ``rejected``
        (empty), ``traj_*`` (the retained detections).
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
    return {"frame": frames, "ground_xy": xy, "heading": head, "alpha": alpha, "key": key,
            "hypothesis": np.full(K, -1), "rejected": np.zeros(0, bool), "traj_frame": frames.copy(),
            "traj_xy": xy.copy(), "traj_heading": head.copy()}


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
