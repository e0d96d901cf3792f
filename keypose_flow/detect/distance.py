"""Per-orientation truncated distance transforms of an oriented edge map.

``D[b, y, x]`` is the distance in pixels from (x, y) to the nearest edge pixel whose orientation bin
is ``b``, relaxed to the neighbouring bins with a penalty (``min(d_b, d_{b±1} + bin_penalty)``, bins
wrapping modulo π) and truncated at ``tau``. A template contour point of orientation bin ``b`` at
image position p then costs ``D[b][p]``: the oriented chamfer distance is a mean of such look-ups.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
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
    # bin + 1 at edge pixels, 0 elsewhere: one comparison per bin makes its source image
    code = np.zeros((H, W), np.uint8)
    sel = edges & (np.asarray(bins) >= 0) & (np.asarray(bins) < n_bins)
    code[sel] = np.asarray(bins)[sel].astype(np.uint8) + 1
    counts = np.bincount(code.ravel(), minlength=n_bins + 1)
    raw = np.empty((n_bins, H, W), np.float32)
    for b in range(n_bins):  # loop over orientation bins, each a whole-image cv2 call
        if counts[b + 1] == 0:
            raw[b] = tau
        else:
            src = cv2.compare(code, b + 1, cv2.CMP_NE)          # 0 on the bin's edges, 255 elsewhere
            raw[b] = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_5)
    D = raw.copy()
    if n_bins > 1 and np.isfinite(bin_penalty):
        # min(d_b, d_{b-1} + penalty, d_{b+1} + penalty), bins wrapping
        for b in range(n_bins):
            for nb in ((b - 1) % n_bins, (b + 1) % n_bins):
                if nb != b:
                    np.minimum(D[b], raw[nb] + np.float32(bin_penalty), out=D[b])
    np.minimum(D, np.float32(tau), out=D)
    return D.astype(dtype, copy=False)
