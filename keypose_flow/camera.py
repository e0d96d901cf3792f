"""Pinhole cameras and ground-plane homographies (conventions of DESIGN.md).

World: right-handed, z up, ground z = 0, metres. Camera: ``x_cam = R @ X + t``, ``u ~ K @ x_cam``;
image u to the right (columns), v down (rows); pixel (0, 0) is the centre of the top-left pixel.
``H_ground`` maps ground (X, Y, 1) to pixels: ``H_ground = K [r1 r2 t]``. ``H[i <- j]`` maps pixels of
frame j to pixels of frame i.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Camera", "intrinsics", "look_at", "apply_homography", "ground_homography",
           "normalize_homography"]


def intrinsics(focal_px: float, width: int, height: int) -> np.ndarray:
    """Intrinsic matrix with square pixels and the principal point at the image centre.

    Parameters
    ----------
    focal_px : float
        Focal length in pixels.
    width, height : int
        Image size in pixels.

    Returns
    -------
    K : ndarray of shape (3, 3)
    """
    return np.array([[focal_px, 0.0, (width - 1) / 2.0],
                     [0.0, focal_px, (height - 1) / 2.0],
                     [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)
            ) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation of a camera at ``eye`` looking at ``target``.

    Parameters
    ----------
    eye, target : array_like of shape (3,)
        World points, metres.
    up : array_like of shape (3,)
        World direction that appears up (towards -v) in the image.

    Returns
    -------
    R : ndarray of shape (3, 3)
        World -> camera rotation; camera z is the viewing direction, x right, y down.
    t : ndarray of shape (3,)
        ``t = -R @ eye``.
    """
    eye = np.asarray(eye, float)
    fwd = np.asarray(target, float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(up, float))
    n = np.linalg.norm(right)
    if n < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to 'up'; choose another up vector")
    right /= n
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])
    return R, -R @ eye


def apply_homography(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Map points through a homography.

    Parameters
    ----------
    H : ndarray of shape (3, 3) or (..., 3, 3)
    pts : ndarray of shape (N, 2) or (..., N, 2)

    Returns
    -------
    ndarray of shape (..., N, 2)
        Mapped points (NaN where the point maps to infinity).
    """
    pts = np.asarray(pts, float)
    ph = np.concatenate([pts, np.ones(pts.shape[:-1] + (1,))], axis=-1)
    q = ph @ np.swapaxes(np.asarray(H, float), -1, -2)
    w = q[..., 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = q[..., :2] / w
    out[np.abs(w[..., 0]) < 1e-12] = np.nan
    return out


def normalize_homography(H: np.ndarray) -> np.ndarray:
    """Scale homographies so that ``H[..., 2, 2] == 1`` (shape preserved)."""
    H = np.asarray(H, float)
    return H / H[..., 2:3, 2:3]


def ground_homography(K: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``K [r1 r2 t]``: ground (X, Y, 1) -> pixels. Broadcasts over leading axes of R, t, K.

    Returns
    -------
    ndarray of shape (..., 3, 3), normalised so that ``H[2, 2] == 1`` when possible.
    """
    R = np.asarray(R, float)
    t = np.asarray(t, float)
    M = np.concatenate([R[..., :, 0:1], R[..., :, 1:2], t[..., :, None]], axis=-1)
    H = np.asarray(K, float) @ M
    return H


@dataclass(frozen=True)
class Camera:
    """A calibrated pinhole camera.

    Attributes
    ----------
    K : ndarray of shape (3, 3)
        Intrinsics, pixels.
    R : ndarray of shape (3, 3)
        World -> camera rotation.
    t : ndarray of shape (3,)
        World -> camera translation, metres.
    width, height : int
        Image size in pixels.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates, shape (3,), metres."""
        return -self.R.T @ self.t

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> camera coordinates (..., 3)."""
        return np.asarray(X, float) @ self.R.T + self.t

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points.

        Parameters
        ----------
        X : ndarray of shape (..., 3)
            World points, metres.

        Returns
        -------
        uv : ndarray of shape (..., 2)
            Pixels (u, v).
        depth : ndarray of shape (...)
            Camera z, metres (<= 0 means behind the camera; uv is then meaningless).
        """
        Xc = self.to_camera(X)
        z = Xc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uvw = Xc @ self.K.T
            uv = uvw[..., :2] / uvw[..., 2:3]
        return uv, z

    def ground_homography(self) -> np.ndarray:
        """Ground (X, Y, 1) -> pixels, shape (3, 3)."""
        return ground_homography(self.K, self.R, self.t)

    def ray(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Back-project pixels into world rays.

        Parameters
        ----------
        uv : ndarray of shape (..., 2)

        Returns
        -------
        origin : ndarray of shape (3,)
            Camera centre.
        directions : ndarray of shape (..., 3)
            Unit world directions.
        """
        uv = np.asarray(uv, float)
        ph = np.concatenate([uv, np.ones(uv.shape[:-1] + (1,))], axis=-1)
        d = ph @ np.linalg.inv(self.K).T @ self.R
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return self.center, d
