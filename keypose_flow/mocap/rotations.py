"""Rotation utilities, vectorised over any leading axes.

Conventions: rotation matrices act on column vectors (``v' = R @ v``); rotation vectors (axis × angle,
radians) and unit quaternions ``(w, x, y, z)`` (scalar first) describe the same rotations. Euler angles
are composed as in the CMU ASF/AMC files: the first named axis is applied first, e.g. ``"xyz"`` gives
``Rz @ Ry @ Rx``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["rotvec_to_matrix", "matrix_to_rotvec", "rotvec_to_quat", "quat_to_rotvec",
           "quat_to_matrix", "matrix_to_quat", "quat_multiply", "quat_conjugate", "quat_slerp",
           "quat_mean", "euler_to_matrix", "matrix_to_euler", "axis_rotation", "rot_z"]

_EPS = 1e-12


def axis_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about one coordinate axis.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    angle : ndarray of shape (...,)
        Radians.

    Returns
    -------
    ndarray of shape (..., 3, 3)
    """
    a = np.asarray(angle, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    ax = axis.lower()
    if ax == "x":
        m = [[o, z, z], [z, c, -s], [z, s, c]]
    elif ax == "y":
        m = [[c, z, s], [z, o, z], [-s, z, c]]
    elif ax == "z":
        m = [[c, -s, z], [s, c, z], [z, z, o]]
    else:
        raise ValueError(f"axis_rotation: axis must be 'x', 'y' or 'z', got {axis!r}")
    return np.stack([np.stack(r, axis=-1) for r in m], axis=-2)


def rot_z(theta: np.ndarray) -> np.ndarray:
    """Rotation about +z by ``theta`` radians, shape (..., 3, 3)."""
    return axis_rotation("z", theta)


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Compose rotations about the axes named in ``order``, the first applied first.

    Parameters
    ----------
    angles : ndarray of shape (..., k)
        Radians, one per letter of ``order``.
    order : str
        k letters from "xyz", e.g. ``"xyz"`` -> ``Rz @ Ry @ Rx``. The empty string gives identities.

    Returns
    -------
    ndarray of shape (..., 3, 3)
    """
    angles = np.asarray(angles, float)
    if angles.shape[-1] != len(order):
        raise ValueError(f"euler_to_matrix: {angles.shape[-1]} angles for order {order!r}")
    out = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for i, ax in enumerate(order):
        out = axis_rotation(ax, angles[..., i]) @ out
    return out


def matrix_to_euler(R: np.ndarray, order: str) -> np.ndarray:
    """Inverse of :func:`euler_to_matrix` for a permutation ``order`` of "xyz".

    Returns
    -------
    ndarray of shape (..., 3)
        Radians; the middle angle lies in [-π/2, π/2].
    """
    if sorted(order.lower()) != ["x", "y", "z"]:
        raise ValueError(f"matrix_to_euler: order must be a permutation of 'xyz', got {order!r}")
    R = np.asarray(R, float)
    idx = {"x": 0, "y": 1, "z": 2}
    i, j, k = (idx[c] for c in order.lower())
    # R = R_k R_j R_i; parity of the permutation (i, j, k)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    sj = np.clip(-sign * R[..., k, i], -1.0, 1.0)
    a_j = np.arcsin(sj)
    a_i = np.arctan2(sign * R[..., k, j], R[..., k, k])
    a_k = np.arctan2(sign * R[..., j, i], R[..., i, i])
    # gimbal lock: cos(a_j) ~ 0 -> put everything in a_i
    lock = np.abs(np.cos(a_j)) < 1e-9
    if np.any(lock):
        a_k = np.where(lock, 0.0, a_k)
        a_i = np.where(lock, np.arctan2(-sign * R[..., j, k], R[..., j, j]), a_i)
    return np.stack([a_i, a_j, a_k], axis=-1)


def rotvec_to_quat(rv: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) radians -> unit quaternions (..., 4), ``w >= 0``."""
    rv = np.asarray(rv, float)
    th = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * th
    # sin(θ/2)/θ with its series near 0
    k = np.where(th > 1e-8, np.sin(half) / np.maximum(th, _EPS), 0.5 - th ** 2 / 48.0)
    q = np.concatenate([np.cos(half), k * rv], axis=-1)
    return q


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) -> rotation vectors (..., 3) with angle in [0, π]."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., :1] < 0, -q, q)
    w = np.clip(q[..., 0:1], -1.0, 1.0)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    th = 2.0 * np.arctan2(s, w)
    k = np.where(s > 1e-8, th / np.maximum(s, _EPS), 2.0 / np.maximum(w, _EPS))
    return k * v


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) ``(w, x, y, z)`` -> rotation matrices (..., 3, 3)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return np.stack([np.stack(r, axis=-1) for r in m], axis=-2)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) with ``w >= 0`` (Shepperd's method)."""
    R = np.asarray(R, float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    choice = np.argmax(cand, axis=-1)
    qs = []
    s0 = np.sqrt(np.maximum(1.0 + tr, _EPS)) * 2
    qs.append(np.stack([0.25 * s0, (R[..., 2, 1] - R[..., 1, 2]) / s0,
                        (R[..., 0, 2] - R[..., 2, 0]) / s0, (R[..., 1, 0] - R[..., 0, 1]) / s0], -1))
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, _EPS)) * 2
    qs.append(np.stack([(R[..., 2, 1] - R[..., 1, 2]) / s1, 0.25 * s1,
                        (R[..., 0, 1] + R[..., 1, 0]) / s1, (R[..., 0, 2] + R[..., 2, 0]) / s1], -1))
    s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, _EPS)) * 2
    qs.append(np.stack([(R[..., 0, 2] - R[..., 2, 0]) / s2, (R[..., 0, 1] + R[..., 1, 0]) / s2,
                        0.25 * s2, (R[..., 1, 2] + R[..., 2, 1]) / s2], -1))
    s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, _EPS)) * 2
    qs.append(np.stack([(R[..., 1, 0] - R[..., 0, 1]) / s3, (R[..., 0, 2] + R[..., 2, 0]) / s3,
                        (R[..., 1, 2] + R[..., 2, 1]) / s3, 0.25 * s3], -1))
    allq = np.stack(qs, axis=-2)  # (..., 4 cases, 4)
    q = np.take_along_axis(allq, choice[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def rotvec_to_matrix(rv: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) radians -> matrices (..., 3, 3) (Rodrigues)."""
    rv = np.asarray(rv, float)
    th = np.linalg.norm(rv, axis=-1)[..., None, None]
    K = np.zeros(rv.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -rv[..., 2], rv[..., 1]
    K[..., 1, 0], K[..., 1, 2] = rv[..., 2], -rv[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -rv[..., 1], rv[..., 0]
    small = th < 1e-6
    a = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(th) / np.where(small, 1.0, th))
    b = np.where(small, 0.5 - th ** 2 / 24.0, (1.0 - np.cos(th)) / np.where(small, 1.0, th ** 2))
    return np.eye(3) + a * K + b * (K @ K)


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> rotation vectors (..., 3), angle in [0, π]."""
    return quat_to_rotvec(matrix_to_quat(R))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` (apply b, then a), broadcasting, shape (..., 4)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions (..., 4)."""
    q = np.array(q, float)
    q[..., 1:] *= -1.0
    return q


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation along the shorter arc, broadcasting.

    Parameters
    ----------
    q0, q1 : ndarray of shape (..., 4)
        Unit quaternions.
    t : ndarray of shape (...,)
        Interpolation parameter, 0 gives q0 and 1 gives q1.

    Returns
    -------
    ndarray of shape (..., 4)
    """
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    t = np.asarray(t, float)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    th = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(th)
    lin = s < 1e-6
    w0 = np.where(lin, 1.0 - t, np.sin((1.0 - t) * th) / np.where(lin, 1.0, s))
    w1 = np.where(lin, t, np.sin(t * th) / np.where(lin, 1.0, s))
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_mean(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Chordal L2 mean of unit quaternions along ``axis`` (largest eigenvector of Σ q qᵀ).

    Parameters
    ----------
    q : ndarray of shape (..., 4)
    axis : int
        The axis averaged over (not the last one).

    Returns
    -------
    ndarray with ``axis`` removed, last dimension 4, ``w >= 0``.
    """
    q = np.moveaxis(np.asarray(q, float), axis, -2)  # (..., n, 4)
    M = np.einsum("...ni,...nj->...ij", q, q)
    _, vec = np.linalg.eigh(M)
    m = vec[..., :, -1]
    return np.where(m[..., :1] < 0, -m, m)
