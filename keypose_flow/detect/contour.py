"""Oriented contour points of a binary silhouette, subsampled evenly along its outline."""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

from .edges import gradient_orientation, orientation_bins

__all__ = ["silhouette_contour", "even_subsample"]


def even_subsample(n_total: int, n: int) -> np.ndarray:
    """``n`` indices spread evenly over ``range(n_total)`` (all of them if ``n >= n_total``)."""
    if n >= n_total:
        return np.arange(n_total)
    return np.floor((np.arange(n) + 0.5) * n_total / n).astype(np.int64)


def silhouette_contour(mask: np.ndarray, n_bins: int, n_points: int | None = None,
                       min_area: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Outline pixels of a silhouette with their orientation bins.

    The outline is every external and internal contour of the mask (holes between the legs or
    arms count); the orientation is that of the gradient of the lightly blurred mask, which is
    normal to the outline, quantised as image edges are (:func:`.edges.orientation_bins`).

    Parameters
    ----------
    mask : ndarray of shape (h, w), bool
    n_bins : int
    n_points : int, optional
        Keep this many points spread evenly along the outline (default: all).
    min_area : float
        Contours enclosing fewer pixels are dropped (specks).

    Returns
    -------
    xy : ndarray of shape (n, 2), int32
        (column, row) of the outline pixels.
    bins : ndarray of shape (n,), int8
    """
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    contours = [c[:, 0, :] for c in contours if len(c) >= 3 and
                max(cv2.contourArea(c), len(c)) >= min_area]
    if not contours:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int8)
    xy = np.concatenate(contours).astype(np.int32)
    if n_points is not None:
        xy = xy[even_subsample(len(xy), n_points)]
    blurred = cv2.GaussianBlur(m.astype(np.float32), (0, 0), 1.0)
    _, ang = gradient_orientation(blurred)
    return xy, orientation_bins(ang[xy[:, 1], xy[:, 0]], n_bins)
