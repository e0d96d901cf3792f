"""Side-view renderings of the recovered 3-D skeleton (orthographic, a virtual camera beside the person)."""
from __future__ import annotations

from typing import Sequence

from keypose_flow.lazy import cv2
import numpy as np

from .skeleton import draw_skeleton, marker_bones, marker_sides

__all__ = ["side_axis", "sideview_frames", "filmstrip"]


def side_axis(root_xy: np.ndarray, heading: np.ndarray | None = None) -> np.ndarray:
    """Horizontal unit vector (2,) along which the side view looks *across* the motion.

    The image's horizontal axis is the main direction of travel (first principal axis of the root
    path); when the root barely moves (golf), it is the mean facing direction, so that the person is
    seen from their side either way.

    Parameters
    ----------
    root_xy : ndarray of shape (T, 2)
        Root ground positions, metres.
    heading : ndarray of shape (T,), optional
        Radians; used when the root travels less than 0.5 m.

    Returns
    -------
    ndarray of shape (2,)
        Unit vector of the image's +u axis on the ground.
    """
    xy = np.asarray(root_xy, float)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if len(xy) >= 2 and np.linalg.norm(xy.max(0) - xy.min(0)) > 0.5:
        c = xy - xy.mean(0)
        _, _, Vt = np.linalg.svd(c, full_matrices=False)
        a = Vt[0]
        if np.dot(xy[-1] - xy[0], a) < 0:
            a = -a
        return a / np.linalg.norm(a)
    if heading is not None and np.isfinite(heading).any():
        h = np.nanmean(np.exp(1j * np.asarray(heading, float)))
        return np.array([np.real(h), np.imag(h)]) / max(abs(h), 1e-9)
    return np.array([1.0, 0.0])


def _ortho(X: np.ndarray, centre: np.ndarray, axis: np.ndarray, px_per_m: float, w: int, h: int,
           ground_row: float) -> np.ndarray:
    """Orthographic projection of (..., 3) world points to pixels (u right along ``axis``, v down)."""
    d = X[..., :2] - centre[..., None, :2] if X.ndim == 3 else X[..., :2] - centre[:2]
    u = w / 2.0 + px_per_m * (d @ axis)
    v = ground_row - px_per_m * X[..., 2]
    return np.stack([u, v], axis=-1)


def sideview_frames(markers: np.ndarray, marker_names: Sequence[str], root_xy: np.ndarray,
                    valid: np.ndarray | None = None, heading: np.ndarray | None = None,
                    gt_markers: np.ndarray | None = None, size: tuple[int, int] = (240, 240),
                    metres_tall: float = 2.4, follow: bool = True) -> np.ndarray:
    """Render the skeleton from the side, one image per frame.

    Parameters
    ----------
    markers : ndarray of shape (T, J, 3)
        World metres.
    marker_names : sequence of str
    root_xy : ndarray of shape (T, 2)
        Root ground positions (used to centre the view and choose the side axis), metres.
    valid : ndarray of shape (T,) bool, optional
    heading : ndarray of shape (T,), optional
        Radians (side axis for a person who stays put).
    gt_markers : ndarray of shape (T, J, 3), optional
        Drawn grey behind the estimate.
    size : (height, width)
        Pixels of every image.
    metres_tall : float
        World height shown by the image.
    follow : bool
        Centre every frame on its own root (True) or on the mean root (False: the person moves across).

    Returns
    -------
    ndarray of shape (T, h, w, 3) uint8 BGR
        White background, a grey ground line, and a tick every metre along the ground.
    """
    markers = np.asarray(markers, float)
    T = len(markers)
    h, w = size
    valid = np.ones(T, bool) if valid is None else np.asarray(valid, bool)
    root_xy = np.asarray(root_xy, float)[:, :2]
    axis = side_axis(root_xy[valid] if valid.any() else root_xy, heading)
    px = h / metres_tall
    ground = h - 0.08 * h
    centres = root_xy if follow else np.broadcast_to(np.nanmean(root_xy[valid] if valid.any() else root_xy, 0),
                                                     root_xy.shape)
    centres = np.where(np.isfinite(centres), centres, 0.0)
    uv = _ortho(markers, centres, axis, px, w, h, ground)
    uv_gt = _ortho(np.asarray(gt_markers, float), centres, axis, px, w, h, ground) if gt_markers is not None else None
    bones, sides = marker_bones(marker_names), marker_sides(marker_names)
    out = np.full((T, h, w, 3), 255, np.uint8)
    grey = ((170, 170, 170),) * 3
    for i in range(T):
        img = out[i]
        cv2.line(img, (0, int(ground)), (w - 1, int(ground)), (150, 150, 150), 1)
        off = (centres[i] @ axis) * px
        first = int(np.ceil((-w / 2 + off) / px))
        for k in range(first, first + int(w / px) + 2):  # metre ticks scroll with the person
            x = int(round(w / 2 + k * px - off))
            cv2.line(img, (x, int(ground)), (x, int(ground) + 5), (150, 150, 150), 1)
        if uv_gt is not None:
            draw_skeleton(img, uv_gt[i], bones, sides, thickness=1, colors=grey, joint_radius=0)
        if valid[i]:
            draw_skeleton(img, uv[i], bones, sides, thickness=2)
        cv2.putText(img, f"{i}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def filmstrip(images: np.ndarray, indices: Sequence[int]) -> np.ndarray:
    """Concatenate selected images side by side, shape (h, w * len(indices), 3)."""
    idx = [int(i) for i in indices]
    if not idx:
        raise ValueError("filmstrip: no frame index given")
    return np.concatenate([images[i] for i in idx], axis=1)
