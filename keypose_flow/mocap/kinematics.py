"""Vectorised forward kinematics over frames."""
from __future__ import annotations

import numpy as np

from .rotations import rotvec_to_matrix
from .skeleton import Skeleton

__all__ = ["forward_kinematics"]


def forward_kinematics(skeleton: Skeleton, root_pos: np.ndarray, rotations: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and world rotations of every bone.

    ``W_root = R(rotations[:, 0])``, ``W_b = W_parent(b) @ R(rotations[:, b])`` and
    ``joints[:, b] = joints[:, parent(b)] + W_b @ offsets[b]``, ``joints[:, 0] = root_pos``.

    Parameters
    ----------
    skeleton : Skeleton
        B bones.
    root_pos : ndarray of shape (T, 3) or (..., 3)
        Root positions, metres.
    rotations : ndarray of shape (T, B, 3) or (..., B, 3)
        Local rotation vectors, radians.

    Returns
    -------
    joints : ndarray of shape (T, B, 3)
        World position of each bone's end (the root's: the root position), metres.
    world_rot : ndarray of shape (T, B, 3, 3)
        World rotation of each bone.
    """
    rotations = np.asarray(rotations, float)
    root_pos = np.asarray(root_pos, float)
    B = skeleton.n_bones
    if rotations.shape[-2:] != (B, 3):
        raise ValueError(f"forward_kinematics: rotations must be (..., {B}, 3) for skeleton "
                         f"{skeleton.name!r}, got {rotations.shape}")
    lead = rotations.shape[:-2]
    if root_pos.shape != lead + (3,):
        raise ValueError(f"forward_kinematics: root_pos must be {lead + (3,)}, got {root_pos.shape}")
    L = rotvec_to_matrix(rotations)  # (..., B, 3, 3)
    W = np.empty_like(L)
    J = np.empty(lead + (B, 3))
    W[..., 0, :, :] = L[..., 0, :, :]
    J[..., 0, :] = root_pos
    par = skeleton.parents
    off = skeleton.offsets
    for b in range(1, B):  # loop over bones only; frames are vectorised
        p = par[b]
        W[..., b, :, :] = W[..., p, :, :] @ L[..., b, :, :]
        J[..., b, :] = J[..., p, :] + W[..., b, :, :] @ off[b]
    return J, W
