"""Per-frame 3-D poses (the ``poses`` artefact of docs/ARCHITECTURE.md) from motion parameters."""
from __future__ import annotations

import numpy as np

from ..mocap.markers import markers_from_joints
from ..mocap.rotations import matrix_to_rotvec, rot_z, rotvec_to_matrix

__all__ = ["poses_artefact"]


def poses_artefact(model, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray,
                   heading: np.ndarray, valid: np.ndarray) -> dict:
    """The ``poses`` fields of T frames.

    Parameters
    ----------
    model : MotionModel
    phase : ndarray of shape (T,)
    alpha : ndarray of shape (T, m)
    root_xy : ndarray of shape (T, 2)
        Metres.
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
    joints = model.joints(phase, alpha, root_xy, heading)
    pose = model.pose(phase, alpha)
    rot = np.array(pose.rotations, float, copy=True)
    rot[:, 0] = matrix_to_rotvec(rot_z(heading) @ rotvec_to_matrix(rot[:, 0]))
    markers = markers_from_joints(model.skeleton, joints)
    return {"phase": phase, "alpha": alpha, "root_pos": joints[:, 0].copy(),
            "heading": np.pi - np.mod(np.pi - heading, 2 * np.pi), "rotations": rot,
            "joints": joints, "markers": markers, "valid": np.asarray(valid, bool)}
