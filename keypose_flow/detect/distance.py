"""Per-orientation truncated distance transforms of an oriented edge map.

``D[b, y, x]`` is the distance in pixels from (x, y) to the nearest edge pixel whose orientation bin
is ``b``, relaxed to the neighbouring bins with a penalty (``min(d_b, d_{b±1} + bin_penalty)``, bins
wrapping modulo π) and truncated at ``tau``. A template contour point of orientation bin ``b`` at
image position p then costs ``D[b][p]``: the oriented chamfer distance is a mean of such look-ups.
"""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ["oriented_distance_transforms"]


def oriented_distance_transforms(edges: np.ndarray, bins: np.ndarray, n_bins: int,
                                 tau: float = 12.0, bin_penalty: float = 3.0,
                                 dtype=np.float32) -> np.ndarray:
    """Truncated distance transform of each orientation bin's edges.

    Parameters
    ----------
    edges : ndarray of shape (H, W), bool
        Edge pixels.
    bins : ndarray of shape (H, W), int
        Orientation bin of each edge pixel in [0, n_bins) (ignored elsewhere).
    n_bins : int
    tau : float
        Truncation distance, pixels: no look-up costs more, so a missing limb or clutter far away
        costs a bounded amount.
    bin_penalty : float
        Extra cost, pixels, of matching an edge in a neighbouring orientation bin (0 disables the
        relaxation to neighbours... use a large value to forbid it).

    Returns
    -------
    D : ndarray of shape (n_bins, H, W)
        Distances in pixels, in [0, tau].
    """
    edges = np.asarray(edges, bool)
    if edges.shape != np.shape(bins):
        raise ValueError(f"oriented_distance_transforms: edges {edges.shape} and bins "
                         f"{np.shape(bins)} must have the same shape")
    H, W = edges.shape
    raw = np.empty((n_bins, H, W), np.float32)
    for b in range(n_bins):  # loop over orientation bins, each a whole-image cv2 call
        src = np.where(edges & (bins == b), 0, 255).astype(np.uint8)
        if src.min() > 0:
            raw[b] = tau
        else:
            raw[b] = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_5)
    D = raw.copy()
    if n_bins > 1 and np.isfinite(bin_penalty):
        np.minimum(D, np.roll(raw, 1, axis=0) + bin_penalty, out=D)
        np.minimum(D, np.roll(raw, -1, axis=0) + bin_penalty, out=D)
    np.minimum(D, tau, out=D)
    return D.astype(dtype, copy=False)
