"""Per-frame 3-D poses (the ``poses`` artefact of docs/ARCHITECTURE.md) from motion parameters.

**Body scale.** A person ``s`` times the standard body's size (``body_scale``, the ``Poses`` field) is
the standard skeleton with every offset times ``s`` (:meth:`Skeleton.scaled`), every part radius times
``s`` (:func:`keypose_flow.body.standard_body`), and the motion model's root offset — the root's height
and its horizontal sway — times ``s``. Forward kinematics is linear in the offsets for fixed rotations,
so that body's joints are the standard body's scaled about the ground reference point ``(X, Y, 0)``:
``J_s = g + s (J_1 − g)`` (:func:`scale_about_ground`). The feet of a body standing on z = 0 stay on
z = 0, and the ground point the linker measured stays where it is; only the body around it grows.
"""
from __future__ import annotations

import numpy as np

from ..mocap.kinematics import forward_kinematics
from ..mocap.markers import markers_from_joints

__all__ = ["poses_artefact", "reference_root_xy", "scale_about_ground", "body_joints", "check_body_scale"]


def check_body_scale(body_scale, where: str = "body_scale") -> float:
    """``body_scale`` as a float; ``ValueError`` naming ``where`` unless it is positive and finite."""
    s = float(body_scale)
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"{where}: the body scale must be a positive finite factor (1.0 = the standard "
                         f"body), got {body_scale!r}")
    return s


def scale_about_ground(joints: np.ndarray, root_xy: np.ndarray, body_scale: float) -> np.ndarray:
    """Joints of a body ``body_scale`` times the standard size, from the standard body's joints.

    Parameters
    ----------
    joints : ndarray of shape (n, B, 3)
        The standard body's joints, world metres (``MotionModel.joints`` at ``root_xy``).
    root_xy : ndarray of shape (n, 2) or (2,)
        Ground reference point the body was placed at, metres.
    body_scale : float
        Positive factor; 1.0 returns ``joints`` unchanged (the same array).

    Returns
    -------
    ndarray of shape (n, B, 3)
        ``g + s (joints − g)`` with ``g = (root_xy, 0)``, metres.
    """
    s = check_body_scale(body_scale, "scale_about_ground")
    if s == 1.0:
        return joints
    J = np.asarray(joints, float)
    g = np.zeros(J.shape[:-2] + (3,))
    g[..., :2] = np.broadcast_to(np.asarray(root_xy, float), J.shape[:-2] + (2,))
    return g[..., None, :] + s * (J - g[..., None, :])


def body_joints(model, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray, heading: np.ndarray,
                body_scale: float = 1.0) -> np.ndarray:
    """World joints (n, B, 3), metres, of the motion model's body at ``body_scale`` times its size
    (``MotionModel.joints`` then :func:`scale_about_ground`)."""
    root_xy = np.asarray(root_xy, float)
    J = model.joints(np.asarray(phase, float), np.asarray(alpha, float), root_xy, np.asarray(heading, float))
    return scale_about_ground(J, root_xy, body_scale)


def poses_artefact(model, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray,
                   heading: np.ndarray, valid: np.ndarray, body_scale: float = 1.0,
                   frame_kind: np.ndarray | None = None) -> dict:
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
    body_scale : float
        Size of the body / the standard body's (see the module doc); 1.0: the standard body.
    frame_kind : ndarray of shape (T,) int, optional
        How each frame's pose came about (0 refined, 1 interpolated, 2 held, 3 extrapolated); all 0 when
        not given, as the ``Poses`` view reads an artefact without it.

    Returns
    -------
    dict
        ``phase``, ``alpha``, ``root_pos (T, 3)``, ``heading (T,)`` (wrapped to (-pi, pi]),
        ``rotations (T, B, 3)`` local rotation vectors with the root's in world axes,
        ``joints (T, B, 3)``, ``markers (T, 15, 3)`` world metres, ``valid``, ``body_scale``, ``frame_kind (T,)`` int8.
        ``rotations`` drive ``model.skeleton.scaled(body_scale)`` from ``root_pos`` to ``joints``.
    """
    s = check_body_scale(body_scale, "poses_artefact")
    phase = np.asarray(phase, float)
    alpha = np.asarray(alpha, float)
    root_xy = np.asarray(root_xy, float)
    heading = np.asarray(heading, float)
    root, rot = model.place(model.pose(phase, alpha), root_xy, heading)
    skeleton = model.skeleton if s == 1.0 else model.skeleton.scaled(s)
    if s != 1.0:
        g = np.concatenate([np.broadcast_to(root_xy, (len(root), 2)), np.zeros((len(root), 1))], axis=1)
        root = g + s * (root - g)
    joints = forward_kinematics(skeleton, root, rot)[0]
    markers = markers_from_joints(skeleton, joints)
    return {"phase": phase, "alpha": alpha, "root_pos": joints[:, 0].copy(),
            "heading": np.pi - np.mod(np.pi - heading, 2 * np.pi), "rotations": rot,
            "joints": joints, "markers": markers, "valid": np.asarray(valid, bool), "body_scale": s,
            "frame_kind": (np.zeros(len(phase), np.int8) if frame_kind is None
                           else np.asarray(frame_kind, np.int8).reshape(len(phase)))}


def reference_root_xy(model, phase: np.ndarray, alpha: np.ndarray, root_pos: np.ndarray,
                      heading: np.ndarray, body_scale: float = 1.0) -> np.ndarray:
    """The motion model's ground reference point (T, 2) of poses, the inverse of ``place``.

    ``root_pos = (root_xy, 0) + s Rz(heading) root_offset(phase, alpha)`` (``s = body_scale``), so the
    reference point is the root's ground position minus the rotated, scaled horizontal root offset (a
    walker's sway and uneven progress, a golfer's weight shift of up to ~25 cm).
    """
    s = check_body_scale(body_scale, "reference_root_xy")
    off = model.pose(np.asarray(phase, float), np.asarray(alpha, float)).root_offset   # (T, 3)
    h = np.asarray(heading, float)
    c, sn = np.cos(h), np.sin(h)
    dx = c * off[:, 0] - sn * off[:, 1]
    dy = sn * off[:, 0] + c * off[:, 1]
    return np.asarray(root_pos, float)[:, :2] - s * np.stack([dx, dy], axis=-1)
