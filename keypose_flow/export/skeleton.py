"""Stick figures of the 15 markers: which markers to join, projection, and drawing.

The marker *order* is whatever the scene or motion model says (``marker_names``); bones are found from the
names, so this module does not depend on one ordering of the HumanEva markers.
"""
from __future__ import annotations

import re
from typing import Sequence

from keypose_flow.lazy import cv2
import numpy as np

from ..camera import Camera

__all__ = ["marker_bones", "marker_sides", "project_points", "camera_from_ground_homography",
           "draw_skeleton", "LEFT_BGR", "RIGHT_BGR", "CENTRE_BGR"]

LEFT_BGR = (60, 200, 60)     # green
RIGHT_BGR = (40, 60, 230)    # red
CENTRE_BGR = (230, 200, 40)  # cyan-ish blue

_PARTS = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
_CHAINS = (("thorax", "shoulder"), ("shoulder", "elbow"), ("elbow", "wrist"),
           ("pelvis", "hip"), ("hip", "knee"), ("knee", "ankle"))


def _parse(name: str) -> tuple[str, str]:
    """(side, part) of a marker name: side in {"l", "r", ""}."""
    n = re.sub(r"[^a-z]", "", str(name).lower())
    if n in ("pelvis", "root", "hips", "sacrum"):
        return "", "pelvis"
    if n in ("thorax", "chest", "neck", "spine"):
        return "", "thorax"
    if n.startswith("head"):
        return "", "head"
    for part in _PARTS:
        if n.endswith(part) or n.startswith(part):
            rest = n.replace(part, "", 1)
            if rest in ("l", "left"):
                return "l", part
            if rest in ("r", "right"):
                return "r", part
    raise ValueError(f"marker_bones: cannot read marker name {name!r}; expected pelvis, thorax, head and "
                     "left/right shoulder, elbow, wrist, hip, knee, ankle (e.g. 'lshoulder', 'right_knee')")


def marker_bones(names: Sequence[str]) -> np.ndarray:
    """Pairs of marker indices to join into a stick figure.

    Parameters
    ----------
    names : sequence of str, length J
        Marker names (e.g. ``MARKER_NAMES`` of ``keypose_flow.mocap``).

    Returns
    -------
    ndarray of shape (E, 2) int
        Bones pelvis–thorax, thorax–head, and for each side thorax–shoulder–elbow–wrist and
        pelvis–hip–knee–ankle (those whose markers exist).
    """
    idx = {_parse(n): i for i, n in enumerate(names)}
    bones = []
    for a, b in (("pelvis", "thorax"), ("thorax", "head")):
        if ("", a) in idx and ("", b) in idx:
            bones.append((idx["", a], idx["", b]))
    for side in ("l", "r"):
        for a, b in _CHAINS:
            ka = ("", a) if a in ("thorax", "pelvis") else (side, a)
            kb = (side, b)
            if ka in idx and kb in idx:
                bones.append((idx[ka], idx[kb]))
    return np.array(bones, int).reshape(-1, 2)


def marker_sides(names: Sequence[str]) -> np.ndarray:
    """Side of each marker: ``"l"``, ``"r"`` or ``""`` (centre line), shape (J,) str."""
    return np.array([_parse(n)[0] for n in names])


def project_points(K: np.ndarray, R: np.ndarray, t: np.ndarray, X: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Project per-frame point sets with per-frame cameras.

    Parameters
    ----------
    K : ndarray of shape (3, 3) or (T, 3, 3)
    R : ndarray of shape (T, 3, 3)
        World -> camera rotations.
    t : ndarray of shape (T, 3)
        Metres.
    X : ndarray of shape (T, J, 3)
        World points, metres.

    Returns
    -------
    uv : ndarray of shape (T, J, 2)
        Pixels (NaN behind the camera).
    depth : ndarray of shape (T, J)
        Camera z, metres.
    """
    Xc = np.einsum("tij,tnj->tni", np.asarray(R, float), np.asarray(X, float)) + np.asarray(t, float)[:, None]
    K = np.asarray(K, float)
    Kt = np.broadcast_to(K, (Xc.shape[0], 3, 3)) if K.ndim == 2 else K
    p = np.einsum("tij,tnj->tni", Kt, Xc)
    z = Xc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = p[..., :2] / p[..., 2:3]
    uv[z <= 1e-6] = np.nan
    return uv, z


def camera_from_ground_homography(K: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Recover the camera pose from its ground homography ``H ∝ K [r1 r2 t]``.

    Used to reproject 3-D poses with the method's *own* registration (not the ground-truth camera).

    Parameters
    ----------
    K : ndarray of shape (3, 3) or (T, 3, 3)
    H : ndarray of shape (T, 3, 3)
        Ground (X, Y, 1) -> pixels of each frame.

    Returns
    -------
    R : ndarray of shape (T, 3, 3)
        Nearest rotations (SVD), with the sign chosen so that the camera centre is above the ground.
    t : ndarray of shape (T, 3)
        Metres.
    """
    H = np.asarray(H, float)
    K = np.asarray(K, float)
    Kinv = np.linalg.inv(K)
    A = (Kinv @ H) if K.ndim == 3 else np.einsum("ij,tjk->tik", Kinv, H)
    lam = 2.0 / (np.linalg.norm(A[:, :, 0], axis=1) + np.linalg.norm(A[:, :, 1], axis=1))
    A = A * lam[:, None, None]
    r1, r2, t = A[:, :, 0], A[:, :, 1], A[:, :, 2]
    M = np.stack([r1, r2, np.cross(r1, r2)], axis=-1)
    U, _, Vt = np.linalg.svd(M)
    D = np.ones((len(H), 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    R = U @ (D[:, :, None] * Vt)
    # centre z with this sign; flipping (r1, r2, t) -> (-r1, -r2, -t) keeps r3 and flips the centre
    cz = -np.einsum("tji,tj->ti", R, t)[:, 2]
    flip = cz < 0
    if flip.any():
        F = np.diag([-1.0, -1.0, 1.0])
        R[flip] = R[flip] @ F  # negates the first two columns
        t = t.copy()
        t[flip] = -t[flip]
    return R, t


def draw_skeleton(img: np.ndarray, uv: np.ndarray, bones: np.ndarray, sides: np.ndarray,
                  thickness: int = 2, colors: tuple | None = None, joint_radius: int = 2) -> np.ndarray:
    """Draw one stick figure in place.

    Parameters
    ----------
    img : ndarray of shape (H, W, 3) uint8 BGR
    uv : ndarray of shape (J, 2)
        Marker pixels (non-finite markers are skipped).
    bones : ndarray of shape (E, 2) int
    sides : ndarray of shape (J,) str
        From :func:`marker_sides`; a bone takes the colour of its far end's side.
    colors : (left, right, centre) BGR tuples, optional
        A single colour for everything when all three are equal.

    Returns
    -------
    img
    """
    left, right, centre = colors or (LEFT_BGR, RIGHT_BGR, CENTRE_BGR)
    pal = {"l": left, "r": right, "": centre}
    ok = np.isfinite(uv).all(axis=1) & (np.abs(uv) < 1e5).all(axis=1)
    p = np.round(uv * 16).astype(np.int64) if ok.any() else None
    for a, b in bones:
        if ok[a] and ok[b]:
            cv2.line(img, tuple(map(int, p[a])), tuple(map(int, p[b])), pal[str(sides[b])],
                     thickness, cv2.LINE_AA, shift=4)
    if joint_radius > 0:
        for j in np.nonzero(ok)[0]:
            cv2.circle(img, tuple(map(int, p[j])), joint_radius * 16, pal[str(sides[j])], -1,
                       cv2.LINE_AA, shift=4)
    return img


def camera_list(K: np.ndarray, R: np.ndarray, t: np.ndarray, width: int, height: int) -> list[Camera]:
    """Per-frame :class:`~keypose_flow.camera.Camera` objects from stacked K (3,3)|(T,3,3), R, t."""
    K = np.asarray(K, float)
    return [Camera(K if K.ndim == 2 else K[i], R[i], t[i], int(width), int(height)) for i in range(len(R))]
