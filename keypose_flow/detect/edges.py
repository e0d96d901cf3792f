"""Oriented edges: Canny edge pixels with their gradient orientation quantised into bins.

Orientation is the direction of the image gradient taken modulo π (a dark-to-light edge and a
light-to-dark edge along the same line get the same bin, so a silhouette matches whatever the
contrast of the person against the background). Bin ``b`` of ``n_bins`` covers the angles
``[b π / n_bins − π / (2 n_bins), b π / n_bins + π / (2 n_bins))`` about its centre ``b π / n_bins``.
Templates use the same function on their silhouettes (:func:`orientation_bins`), so image and
template orientations are comparable.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["to_gray", "gradient_orientation", "orientation_bins", "remove_short_edges",
           "oriented_edges"]


def to_gray(image: np.ndarray) -> np.ndarray:
    """Grey level of a BGR uint8 image (H, W, 3), or the image itself if already (H, W)."""
    image = np.asarray(image)
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 2:
        return image
    raise ValueError(f"to_gray: expected an (H, W) or (H, W, 3) image, got shape {image.shape}")


def gradient_orientation(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sobel gradient magnitude and orientation.

    Parameters
    ----------
    gray : ndarray of shape (H, W)
        uint8 or float image.

    Returns
    -------
    magnitude : ndarray of shape (H, W), float32
    angle : ndarray of shape (H, W), float32
        Gradient direction modulo π, radians in [0, π).
    """
    g = np.asarray(gray, np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)
    mag = cv2.magnitude(gx, gy)
    ang = np.mod(np.arctan2(gy, gx), np.pi).astype(np.float32)
    return mag, ang


def orientation_bins(angle: np.ndarray, n_bins: int) -> np.ndarray:
    """Quantise orientations modulo π into ``n_bins`` bins centred on ``b π / n_bins``.

    Parameters
    ----------
    angle : ndarray, radians (any range; taken modulo π)
    n_bins : int

    Returns
    -------
    ndarray of the same shape, int8 in [0, n_bins)
    """
    if n_bins < 1:
        raise ValueError(f"orientation_bins: n_bins must be >= 1, got {n_bins}")
    a = np.mod(np.asarray(angle, np.float64), np.pi)
    return (np.floor(a / (np.pi / n_bins) + 0.5).astype(np.int64) % n_bins).astype(np.int8)


def remove_short_edges(edges: np.ndarray, min_length: int) -> np.ndarray:
    """Drop 8-connected edge fragments of fewer than ``min_length`` pixels (texture, noise).

    Parameters
    ----------
    edges : ndarray of shape (H, W), bool
    min_length : int
        Pixels; 0 or 1 keeps everything.

    Returns
    -------
    ndarray of shape (H, W), bool
    """
    if min_length <= 1:
        return edges
    n, lab, stats, _ = cv2.connectedComponentsWithStats(edges.astype(np.uint8), connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_length
    keep[0] = False
    return keep[lab]


def oriented_edges(image: np.ndarray, n_bins: int = 8, low: float = 40.0, high: float = 100.0,
                   blur_sigma: float = 1.0, min_length: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Canny edges of an image and their quantised orientations.

    Parameters
    ----------
    image : ndarray of shape (H, W, 3) uint8 BGR, or (H, W) grey
    n_bins : int
        Orientation bins over [0, π).
    low, high : float
        Canny hysteresis thresholds on the Sobel gradient magnitude (L1 norm, 3×3 aperture) of the
        blurred grey image.
    blur_sigma : float
        Gaussian pre-smoothing, pixels (0 disables).
    min_length : int
        Edge fragments shorter than this (pixels) are dropped (:func:`remove_short_edges`).

    Returns
    -------
    edges : ndarray of shape (H, W), bool
    bins : ndarray of shape (H, W), int8
        Orientation bin of every pixel (meaningful where ``edges``), −1 elsewhere.
    """
    gray = to_gray(image)
    if blur_sigma > 0:
        gray = cv2.GaussianBlur(gray, (0, 0), blur_sigma, borderType=cv2.BORDER_REPLICATE)
    edges = remove_short_edges(cv2.Canny(gray, low, high, L2gradient=False) > 0, min_length)
    # orientations at the edge pixels only (the same float32 Sobel and arctan2 as gradient_orientation)
    g = np.asarray(gray, np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)
    ang = np.mod(np.arctan2(gy[edges], gx[edges]), np.pi).astype(np.float32)
    bins = np.full(edges.shape, -1, np.int8)
    bins[edges] = orientation_bins(ang, n_bins)
    return edges, bins
