"""Per-frame cameras for the refiner from the registration's ground homographies.

``H_ground[t] ~ K [r1 r2 t]`` (DESIGN.md), so with the intrinsics known ``K^-1 H`` gives the first two
columns of the rotation and the translation up to one scale, fixed by ``|r1| = |r2| = 1`` and by the
camera standing above the ground (its centre ``C_z = -r3 . t > 0``, the rule of
:func:`keypose_flow.registration.geometry.camera_from_ground_homography` and of the exports' cameras);
``r3 = r1 x r2`` and the rotation is projected to the closest orthonormal matrix.

The sign is not chosen by the ground origin lying in front of the camera: a camera that follows a walker
round a circle soon has the origin behind it, and that rule then mirrored the camera below the ground,
every body point behind it (stress scene w35: no image term for the refiner, image support NaN).
"""
from __future__ import annotations

import numpy as np

from ..camera import Camera

__all__ = ["camera_from_ground_homography", "cameras_from_registration", "stack_projections"]


def camera_from_ground_homography(K: np.ndarray, H: np.ndarray, width: int, height: int) -> Camera:
    """Recover the full camera from a ground -> image homography and the intrinsics.

    Parameters
    ----------
    K : ndarray of shape (3, 3)
    H : ndarray of shape (3, 3)
        Ground (X, Y, 1) -> pixels.
    width, height : int
        Image size, pixels.

    Returns
    -------
    Camera
        With ``ground_homography()`` proportional to ``H`` and its centre above the ground.
    """
    M = np.linalg.solve(np.asarray(K, float), np.asarray(H, float))
    s = 2.0 / (np.linalg.norm(M[:, 0]) + np.linalg.norm(M[:, 1]))
    M = M * s
    if np.dot(np.cross(M[:, 0], M[:, 1]), M[:, 2]) > 0:   # centre below the ground: the other sign
        M = -M
    r1, r2, t = M[:, 0], M[:, 1], M[:, 2]
    R0 = np.stack([r1, r2, np.cross(r1, r2)], axis=1)
    U, _, Vt = np.linalg.svd(R0)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return Camera(K=np.asarray(K, float), R=R, t=t, width=int(width), height=int(height))


def cameras_from_registration(K: np.ndarray, H_ground: np.ndarray, width: int, height: int
                              ) -> list[Camera]:
    """One :class:`Camera` per frame from ``H_ground (T, 3, 3)`` (K (3, 3) or (T, 3, 3))."""
    H_ground = np.asarray(H_ground, float)
    K = np.asarray(K, float)
    Ks = np.broadcast_to(K, H_ground.shape) if K.ndim == 2 else K
    return [camera_from_ground_homography(Ks[t], H_ground[t], width, height)
            for t in range(len(H_ground))]


def stack_projections(cameras: list[Camera]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stacked camera matrices for vectorised projection.

    Returns
    -------
    KR : ndarray of shape (T, 3, 3)
        ``K @ R``.
    Kt : ndarray of shape (T, 3)
        ``K @ t``.
    Rz : ndarray of shape (T, 4)
        Third row of ``[R | t]`` (camera depth of a world point: ``Rz[:3] @ X + Rz[3]``).
    """
    KR = np.stack([c.K @ c.R for c in cameras])
    Kt = np.stack([c.K @ c.t for c in cameras])
    Rz = np.stack([np.append(c.R[2], c.t[2]) for c in cameras])
    return KR, Kt, Rz
