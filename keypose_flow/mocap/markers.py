"""The 15 HumanEva virtual markers and the body heading, from CMU-topology joint positions.

Mapping (``joints[:, b]`` is the world position of the **end** of CMU bone b):

=================  ==============================================================
marker             CMU joint
=================  ==============================================================
pelvis             midpoint of the two hip joint centres (ends of l/rhipjoint)
thorax             end of ``thorax`` (base of the neck, where the clavicles start)
head               end of ``head`` (top of the head)
l/r_shoulder       end of ``l/rclavicle`` (= start of the humerus)
l/r_elbow          end of ``l/rhumerus``
l/r_wrist          end of ``l/rradius``
l/r_hip            end of ``l/rhipjoint`` (= start of the femur)
l/r_knee           end of ``l/rfemur``
l/r_ankle          end of ``l/rtibia``
=================  ==============================================================

Order (:data:`MARKER_NAMES`): pelvis, thorax, head, then left shoulder, elbow, wrist, right shoulder,
elbow, wrist, left hip, knee, ankle, right hip, knee, ankle. Use the names, not the positions, when
mapping to other marker sets.
"""
from __future__ import annotations

import numpy as np

from .skeleton import Skeleton

__all__ = ["MARKER_NAMES", "MARKER_BONES", "marker_matrix", "markers_from_joints",
           "heading_from_joints", "PELVIS"]

MARKER_NAMES: tuple[str, ...] = (
    "pelvis", "thorax", "head",
    "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")

#: index of the pelvis marker (root-relative errors subtract it)
PELVIS = 0

#: marker -> CMU bones whose ends are averaged
MARKER_BONES: dict[str, tuple[str, ...]] = {
    "pelvis": ("lhipjoint", "rhipjoint"), "thorax": ("thorax",), "head": ("head",),
    "l_shoulder": ("lclavicle",), "l_elbow": ("lhumerus",), "l_wrist": ("lradius",),
    "r_shoulder": ("rclavicle",), "r_elbow": ("rhumerus",), "r_wrist": ("rradius",),
    "l_hip": ("lhipjoint",), "l_knee": ("lfemur",), "l_ankle": ("ltibia",),
    "r_hip": ("rhipjoint",), "r_knee": ("rfemur",), "r_ankle": ("rtibia",),
}


def marker_matrix(skeleton: Skeleton) -> np.ndarray:
    """Weights ``M (15, B)`` with ``markers = M @ joints`` (rows sum to 1)."""
    M = np.zeros((len(MARKER_NAMES), skeleton.n_bones))
    for i, name in enumerate(MARKER_NAMES):
        bones = MARKER_BONES[name]
        for b in bones:
            M[i, skeleton.index(b)] += 1.0 / len(bones)
    return M


def markers_from_joints(skeleton: Skeleton, joints: np.ndarray) -> np.ndarray:
    """HumanEva markers from CMU-topology joints.

    Parameters
    ----------
    skeleton : Skeleton
        CMU topology (bone names of :data:`keypose_flow.mocap.skeleton.CMU_BONES`).
    joints : ndarray of shape (T, B, 3) or (..., B, 3)
        Bone end positions, metres.

    Returns
    -------
    ndarray of shape (T, 15, 3)
        Markers in :data:`MARKER_NAMES` order, metres.
    """
    joints = np.asarray(joints, float)
    if joints.shape[-2:] != (skeleton.n_bones, 3):
        raise ValueError(f"markers_from_joints: joints must be (..., {skeleton.n_bones}, 3), got "
                         f"{joints.shape}")
    return np.einsum("mb,...bk->...mk", marker_matrix(skeleton), joints)


def heading_from_joints(skeleton: Skeleton, joints: np.ndarray) -> np.ndarray:
    """Heading of the body about +z from the hip line.

    The body's left is the horizontal part of (left hip − right hip); heading θ is such that
    ``left = (−sin θ, cos θ)``, i.e. the body faces ``(cos θ, sin θ)``.

    Parameters
    ----------
    skeleton : Skeleton
    joints : ndarray of shape (T, B, 3) or (..., B, 3)

    Returns
    -------
    ndarray of shape (T,)
        Radians in (−π, π].
    """
    joints = np.asarray(joints, float)
    left = joints[..., skeleton.index("lhipjoint"), :] - joints[..., skeleton.index("rhipjoint"), :]
    return np.arctan2(-left[..., 0], left[..., 1])
