"""Per-frame 3-D poses (the ``poses`` artefact of docs/ARCHITECTURE.md) from motion parameters."""
from __future__ import annotations

import numpy as np

from ..mocap.kinematics import forward_kinematics
from ..mocap.markers import markers_from_joints

__all__ = ["poses_artefact", "reference_root_xy"]


def poses_artefact(model, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray,
                   heading: np.ndarray, valid: np.ndarray) -> dict:
    """The ``poses`` fields of T frames.

    Parameters
    ----------
    model : MotionModel
    phase : ndarray of shape (T,)
    alpha : ndarray of shape (T, m)
    root_xy : ndarray of shape (T, 2)
        Ground reference point of the motion model (``MotionModel.joints``), metres.
    heading : ndarray of shape (T,)
        Radians.
    valid : ndarray of shape (T,) bool

    Returns
    -------
    dict
        ``phase``, ``alpha``, ``root_pos (T, 3)``, ``heading (T,)`` (wrapped to (-pi, pi]),
        ``rotations (T, B, 3)`` local rotation vectors with the root's in world axes,
        ``joints (T, B, 3)``, ``markers (T, 15, 3)`` world metres, ``valid``.
    """
    phase = np.asarray(phase, float)
    alpha = np.asarray(alpha, float)
    root_xy = np.asarray(root_xy, float)
    heading = np.asarray(heading, float)
    root, rot = model.place(model.pose(phase, alpha), root_xy, heading)
    joints = forward_kinematics(model.skeleton, root, rot)[0]
    markers = markers_from_joints(model.skeleton, joints)
    return {"phase": phase, "alpha": alpha, "root_pos": joints[:, 0].copy(),
            "heading": np.pi - np.mod(np.pi - heading, 2 * np.pi), "rotations": rot,
            "joints": joints, "markers": markers, "valid": np.asarray(valid, bool)}


def reference_root_xy(model, phase: np.ndarray, alpha: np.ndarray, root_pos: np.ndarray,
                      heading: np.ndarray) -> np.ndarray:
    """The motion model's ground reference point (T, 2) of poses, the inverse of ``place``.

    ``root_pos = (root_xy, 0) + Rz(heading) root_offset(phase, alpha)``, so the reference point is the
    root's ground position minus the rotated horizontal root offset (a walker's sway and uneven
    progress, a golfer's weight shift of up to ~25 cm).
    """
    off = model.pose(np.asarray(phase, float), np.asarray(alpha, float)).root_offset   # (T, 3)
    h = np.asarray(heading, float)
    c, s = np.cos(h), np.sin(h)
    dx = c * off[:, 0] - s * off[:, 1]
    dy = s * off[:, 0] + c * off[:, 1]
    return np.asarray(root_pos, float)[:, :2] - np.stack([dx, dy], axis=-1)
