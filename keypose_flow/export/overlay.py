"""Overlay of the reprojected 3-D skeleton on the input frames."""
from __future__ import annotations

from typing import Iterable, Iterator, Sequence

from keypose_flow.lazy import cv2
import numpy as np

from .skeleton import draw_skeleton, marker_bones, marker_sides, project_points

__all__ = ["overlay_frames", "overlay_iter", "GT_BGR"]

GT_BGR = (200, 200, 200)


def overlay_frames(frames: np.ndarray, markers: np.ndarray, K: np.ndarray, R: np.ndarray, t: np.ndarray,
                   marker_names: Sequence[str], valid: np.ndarray | None = None,
                   gt_markers: np.ndarray | None = None, thickness: int = 2,
                   label: bool = True) -> np.ndarray:
    """Draw the recovered skeleton (and optionally the true one) on every frame.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
        Input video (not modified).
    markers : ndarray of shape (T, J, 3)
        Recovered markers, world metres.
    K : ndarray of shape (3, 3) or (T, 3, 3)
    R : ndarray of shape (T, 3, 3)
    t : ndarray of shape (T, 3)
        Per-frame camera (e.g. from :func:`~keypose_flow.export.skeleton.camera_from_ground_homography`).
    marker_names : sequence of str, length J
    valid : ndarray of shape (T,) bool, optional
        Frames with a pose; others are drawn without a skeleton.
    gt_markers : ndarray of shape (T, J, 3), optional
        Ground truth drawn thin and grey under the estimate.
    thickness : int
        Line width of the estimate, pixels.
    label : bool
        Write the frame number in the top-left corner.

    Returns
    -------
    ndarray of shape (T, H, W, 3) uint8 BGR
    """
    frames = np.asarray(frames)
    T = len(frames)
    if markers.shape[0] != T or R.shape[0] != T:
        raise ValueError(f"overlay_frames: {T} frames but markers {markers.shape} and cameras {R.shape}; "
                         "pass one pose and one camera per frame")
    return np.stack(list(overlay_iter((f.copy() for f in frames), markers, K, R, t, marker_names, valid,
                                      gt_markers, thickness, label)))


def overlay_iter(frames: Iterable[np.ndarray], markers: np.ndarray, K: np.ndarray, R: np.ndarray, t: np.ndarray,
                 marker_names: Sequence[str], valid: np.ndarray | None = None,
                 gt_markers: np.ndarray | None = None, thickness: int = 2,
                 label: bool = True) -> Iterator[np.ndarray]:
    """:func:`overlay_frames` one frame at a time, drawing **in place** on the frames the iterable yields
    (e.g. the original video's frames read again, with ``K`` of the original pixels); stops at the
    shorter of the frames and the poses."""
    T = markers.shape[0]
    valid = np.ones(T, bool) if valid is None else np.asarray(valid, bool)
    bones = marker_bones(marker_names)
    sides = marker_sides(marker_names)
    uv, _ = project_points(K, R, t, markers)
    uv_gt = project_points(K, R, t, gt_markers)[0] if gt_markers is not None else None
    grey = (GT_BGR, GT_BGR, GT_BGR)
    fs = 0.4 * max(1.0, thickness / 2)
    for i, img in enumerate(frames):
        if i >= T:
            return
        if uv_gt is not None:
            draw_skeleton(img, uv_gt[i], bones, sides, thickness=1, colors=grey, joint_radius=0)
        if valid[i]:
            draw_skeleton(img, uv[i], bones, sides, thickness=thickness, joint_radius=max(2, thickness))
        if label:
            cv2.putText(img, f"{i}", (4, int(14 * fs / 0.4)), cv2.FONT_HERSHEY_SIMPLEX, fs, (255, 255, 255), 1,
                        cv2.LINE_AA)
        yield img
