"""Camera geometry of the automatic calibration: a level-ground camera from (focal, pitch, roll, height).

The camera of the reference frame is parametrised by its focal length ``f`` (pixels, square pixels,
principal point at the image centre), its pitch ``phi`` (radians, > 0 looking down), its roll ``psi``
(radians, rotation about the optical axis) and its height ``h`` above the ground (metres). The ground
frame of the estimate (DESIGN.md: right-handed, z up, ground z = 0, metres) has its origin on the ground
straight below the camera, X to the right of the image and Y along the viewing direction projected on
the ground (away from the camera). So the camera centre is ``(0, 0, h)`` and a person's ground Y is
their horizontal distance ahead of the camera.

The horizon (image of the ground's line at infinity) crosses the image's centre column at
``horizon_v = cy - f tan(phi) / cos(psi)`` (rows, v down).
"""
from __future__ import annotations

import numpy as np

from ..camera import ground_homography, intrinsics, normalize_homography

__all__ = ["level_rotation", "level_camera", "horizon_row", "pitch_from_horizon",
           "horizon_row_of_homography", "camera_from_horizon"]


def level_rotation(pitch: float, roll: float) -> np.ndarray:
    """World -> camera rotation of a camera looking along +Y, pitched down by ``pitch`` and rolled.

    Parameters
    ----------
    pitch : float
        Radians; positive looks down.
    roll : float
        Radians; rotation about the optical axis (applied after the pitch).

    Returns
    -------
    R : ndarray of shape (3, 3)
        Rows are the camera axes (x right, y down, z forward) in world coordinates.
    """
    s, c = np.sin(pitch), np.cos(pitch)
    Rp = np.array([[1.0, 0.0, 0.0], [0.0, -s, -c], [0.0, c, -s]])
    sr, cr = np.sin(roll), np.cos(roll)
    Rz = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Rp


def level_camera(focal_px: float, pitch: float, roll: float, height_m: float, width: int,
                 height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The camera of the estimate's ground frame (camera centre ``(0, 0, height_m)``).

    Parameters
    ----------
    focal_px : float
        Pixels.
    pitch, roll : float
        Radians (see :func:`level_rotation`).
    height_m : float
        Camera height above the ground, metres.
    width, height : int
        Image size, pixels (principal point at the centre).

    Returns
    -------
    K : ndarray of shape (3, 3)
    R : ndarray of shape (3, 3)
    t : ndarray of shape (3,)
        ``t = -R @ (0, 0, height_m)``, metres.
    H_ground : ndarray of shape (3, 3)
        Ground (X, Y, 1) -> pixels, ``H[2, 2] = 1`` when possible.
    """
    K = intrinsics(focal_px, width, height)
    R = level_rotation(pitch, roll)
    t = -R @ np.array([0.0, 0.0, height_m])
    H = ground_homography(K, R, t)
    if abs(H[2, 2]) > 1e-12:
        H = normalize_homography(H)
    return K, R, t, H


def horizon_row(focal_px: float, pitch: float, roll: float, height: int) -> float:
    """Row (pixels) where the horizon crosses the image's centre column."""
    return (height - 1) / 2.0 - focal_px * np.tan(pitch) / np.cos(roll)


def pitch_from_horizon(horizon_v: float, focal_px: float, roll: float, height: int) -> float:
    """Inverse of :func:`horizon_row`: the pitch (radians) that puts the horizon at row ``horizon_v``."""
    return float(np.arctan(((height - 1) / 2.0 - horizon_v) * np.cos(roll) / focal_px))


def horizon_row_of_homography(H: np.ndarray, width: int) -> float:
    """Row where the horizon of a ground homography crosses the centre column (NaN if vertical).

    Parameters
    ----------
    H : ndarray of shape (3, 3)
        Ground -> pixels.
    width : int
        Image width, pixels (the centre column is ``(width - 1) / 2``).
    """
    l = np.linalg.inv(np.asarray(H, float)).T @ np.array([0.0, 0.0, 1.0])
    if abs(l[1]) < 1e-12 * np.abs(l).max():
        return float("nan")
    return float(-(l[0] * (width - 1) / 2.0 + l[2]) / l[1])


def camera_from_horizon(focal_px: float, horizon_v: float, camera_height_m: float, width: int,
                        height: int, roll: float = 0.0
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The camera (and ground homography) fixed by focal length, horizon row and camera height.

    This is what a partial ``camera.yaml`` (``focal_px``, ``horizon_v``, ``camera_height_m``, no ground
    points) describes: a camera ``camera_height_m`` above level ground, looking down so the horizon
    crosses the centre column at ``horizon_v``, with no roll unless given.

    Parameters
    ----------
    focal_px : float
        Pixels, > 0.
    horizon_v : float
        Pixels (rows, v down); may lie outside the image.
    camera_height_m : float
        Metres, > 0.
    width, height : int
        Image size, pixels.
    roll : float
        Radians.

    Returns
    -------
    K, R, t, H_ground : see :func:`level_camera`
    """
    if not (focal_px > 0 and camera_height_m > 0 and np.isfinite(horizon_v)):
        raise ValueError(f"camera_from_horizon: need focal_px > 0, camera_height_m > 0 and a finite "
                         f"horizon_v; got {focal_px}, {camera_height_m}, {horizon_v}")
    pitch = pitch_from_horizon(horizon_v, focal_px, roll, height)
    return level_camera(focal_px, pitch, roll, camera_height_m, width, height)
