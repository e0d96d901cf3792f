"""2-D poses beside the 3-D ones: the 15 markers projected into every frame, in the original video's
pixels (before any resize of the scene), as a CSV that other 2-D pose tools can be compared with."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .skeleton import camera_from_ground_homography, project_points

__all__ = ["project_markers", "poses_2d_table"]


def project_markers(markers: np.ndarray, K: np.ndarray, H_ground: np.ndarray, scale: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Image positions of 3-D markers with the cameras recovered from per-frame ground homographies.

    Parameters
    ----------
    markers : ndarray of shape (T, J, 3)
        World metres.
    K : ndarray of shape (3, 3)
        Intrinsics of the scene's pixels.
    H_ground : ndarray of shape (T, 3, 3)
        Ground -> scene pixels of frame t.
    scale : float
        The scene's resize from the original video (``u_scene = s (u + ½) − ½``); the result is in the
        original video's pixels.

    Returns
    -------
    uv : ndarray of shape (T, J, 2)
        Pixels of the original video (NaN behind the camera).
    depth : ndarray of shape (T, J)
        Metres along the optical axis.
    """
    R, t = camera_from_ground_homography(np.asarray(K, float), np.asarray(H_ground, float))
    uv, depth = project_points(np.asarray(K, float), R, t, np.asarray(markers, float))
    uv = np.where((depth > 0)[..., None], uv, np.nan)
    return (uv + 0.5) / float(scale) - 0.5, depth


def poses_2d_table(uv: np.ndarray, valid: np.ndarray, names: Sequence[str]) -> tuple[list[str], np.ndarray]:
    """Columns ``frame, valid, <joint>_u, <joint>_v`` … and rows (T, 2 + 2J); NaN where not valid."""
    uv = np.asarray(uv, float)
    T, J = uv.shape[:2]
    if len(names) != J:
        raise ValueError(f"poses_2d_table: {J} joints but {len(names)} names")
    v = np.asarray(valid, bool)
    pts = np.where(v[:, None, None], uv, np.nan).reshape(T, 2 * J)
    cols = ["frame", "valid"] + [f"{n}_{a}" for n in names for a in "uv"]
    return cols, np.column_stack([np.arange(T), v.astype(float), pts])
