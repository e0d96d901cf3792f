"""Contour weights: uniform, or learned "Bayesian" weights (after Dimitrijevic et al. 2006).

A template contour point is evidence for the person when, on images of the person, an edge of the
right orientation lies close to it whatever the training variation (other subjects, speeds, swings,
view and elevation jitter), and when, on background clutter, such an edge is rarely that close. Each
point is a small detector "an edge of my orientation within ``delta`` pixels"; with its hit rates
``p_fg`` on foreground variations and ``p_bg`` on clutter, its weight is the log-likelihood ratio of a
hit, ``log(p_fg (1 − p_bg) / (p_bg (1 − p_fg)))``, floored at a small positive fraction of the
template's largest weight so that no point is ignored. Hit rates are Laplace-smoothed.

The clutter is procedural (:func:`clutter_image`): textured noise, straight and curved strokes,
rectangles and blobs, the kinds of structure that make a chamfer matcher fire on a background.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

from .distance import oriented_distance_transforms
from .edges import oriented_edges

__all__ = ["point_distances", "hit_rates", "llr_from_rates", "likelihood_ratio_weights",
           "scene_background_rates", "uniform_weights", "clutter_image",
           "clutter_distance_stacks"]


def point_distances(stack: np.ndarray, anchor: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                    channel: np.ndarray, tau: float) -> np.ndarray:
    """Look up template points in distance images at one or more anchors.

    Parameters
    ----------
    stack : ndarray of shape (C, h, w)
        Oriented distance images, pixels.
    anchor : ndarray of shape (A, 2) or (2,)
        Anchor pixels (x, y).
    dx, dy, channel : ndarray of shape (P,)
        Point offsets (pixels) and channels.
    tau : float
        Distance outside the images.

    Returns
    -------
    ndarray of shape (A, P) (or (P,) for one anchor), pixels
    """
    anchor = np.asarray(anchor)
    single = anchor.ndim == 1
    a = np.atleast_2d(anchor).astype(np.int64)
    x = a[:, 0:1] + np.asarray(dx, np.int64)[None]
    y = a[:, 1:2] + np.asarray(dy, np.int64)[None]
    C, h, w = stack.shape
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    c = np.broadcast_to(np.asarray(channel, np.int64)[None], x.shape)
    out = np.full(x.shape, tau, np.float64)
    out[inside] = stack[c[inside], y[inside], x[inside]]
    return out[0] if single else out


def hit_rates(d: np.ndarray, delta: float = 2.5) -> np.ndarray:
    """Laplace-smoothed fraction of samples (rows) in which each point (column) lies within
    ``delta`` pixels of a like-oriented edge, shape (P,)."""
    d = np.atleast_2d(d)
    return ((d <= delta).sum(axis=0) + 1.0) / (len(d) + 2.0)


def llr_from_rates(p_fg: np.ndarray, p_bg: np.ndarray, floor: float = 0.1) -> np.ndarray:
    """Log-likelihood-ratio weights (summing to 1) from foreground and background hit rates."""
    llr = np.log(p_fg * (1.0 - p_bg)) - np.log(p_bg * (1.0 - p_fg))
    top = llr.max() if len(llr) and llr.max() > 0 else 1.0
    w = np.maximum(llr, floor * top)
    return w / w.sum()


def likelihood_ratio_weights(d_fg: np.ndarray, d_bg: np.ndarray, delta: float = 2.5,
                             floor: float = 0.1) -> np.ndarray:
    """Log-likelihood-ratio weights of template points.

    Parameters
    ----------
    d_fg : ndarray of shape (n_fg, P)
        Distances (pixels) from each point to the nearest like-oriented edge on foreground variations.
    d_bg : ndarray of shape (n_bg, P)
        The same on background clutter.
    delta : float
        A point "hits" when its distance is at most ``delta`` pixels.
    floor : float
        Smallest weight, as a fraction of the largest.

    Returns
    -------
    ndarray of shape (P,)
        Positive weights summing to 1.
    """
    return llr_from_rates(hit_rates(d_fg, delta), hit_rates(d_bg, delta), floor)


def uniform_weights(n: int) -> np.ndarray:
    """Equal weights summing to 1, shape (n,)."""
    return np.full(n, 1.0 / max(n, 1))


def clutter_image(rng: np.random.Generator, shape: tuple[int, int] = (240, 240)) -> np.ndarray:
    """A procedural cluttered background, BGR uint8 of the given (H, W).

    Parameters
    ----------
    rng : numpy.random.Generator
    shape : (H, W)
    """
    H, W = shape
    img = cv2.GaussianBlur(rng.integers(0, 256, (H, W, 3)).astype(np.uint8), (0, 0),
                           float(rng.uniform(2.0, 6.0)))
    img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)
    n = int(rng.integers(8, 20))
    for _ in range(n):
        col = tuple(int(c) for c in rng.integers(0, 256, 3))
        kind = rng.integers(0, 4)
        p = rng.integers(0, [W, H])
        if kind == 0:
            q = rng.integers(0, [W, H])
            cv2.line(img, tuple(map(int, p)), tuple(map(int, q)), col, int(rng.integers(1, 6)))
        elif kind == 1:
            q = p + rng.integers(5, max(6, min(H, W) // 3), 2)
            cv2.rectangle(img, tuple(map(int, p)), tuple(map(int, q)), col, -1)
        elif kind == 2:
            ax = rng.integers(3, max(4, min(H, W) // 6), 2)
            cv2.ellipse(img, tuple(map(int, p)), tuple(map(int, ax)), float(rng.uniform(0, 180)),
                        0, 360, col, -1)
        else:
            pts = (p + rng.normal(0, min(H, W) / 8, (5, 2))).astype(np.int32)
            cv2.polylines(img, [pts], False, col, int(rng.integers(1, 4)))
    return img


def clutter_distance_stacks(rng: np.random.Generator, n_images: int, shape: tuple[int, int],
                            n_bins: int, tau: float, n_slots: int = 3) -> list[np.ndarray]:
    """Oriented distance stacks of procedural clutter (static over the template's frames).

    Returns
    -------
    list of ndarray of shape (n_slots * n_bins, H, W)
    """
    out = []
    for _ in range(n_images):
        e, b = oriented_edges(clutter_image(rng, shape), n_bins)
        D = oriented_distance_transforms(e, b, n_bins, tau)
        out.append(np.concatenate([D] * n_slots))
    return out


def scene_background_rates(stacks: list[np.ndarray], dx: np.ndarray, dy: np.ndarray,
                           channel: np.ndarray, n_bins: int, tau: float,
                           rng: np.random.Generator, n_anchors: int = 64,
                           delta: float = 2.5, chunk: int = 20000) -> np.ndarray:
    """Background hit rates of template points measured on the video itself.

    The person covers a small part of a frame, so template points looked up at random anchors of
    a few frames see mostly the scene's own clutter (tiles, boxes, distractors): a point whose
    orientation the background is full of gets a high rate and, through :func:`llr_from_rates`, a
    low weight.

    Parameters
    ----------
    stacks : list of ndarray of shape (n_bins, H, W)
        Oriented distance images of some frames.
    dx, dy, channel : ndarray of shape (P,)
        All template points (channel = slot · n_bins + bin; the slot is ignored: the background
        is taken as static over three frames).
    n_bins : int
    tau : float
    rng : numpy.random.Generator
    n_anchors : int
        Random anchors per frame.
    delta : float
        Hit distance, pixels.
    chunk : int
        Points per vectorised batch (memory).

    Returns
    -------
    ndarray of shape (P,)
    """
    hits = np.zeros(len(dx))
    n = 0
    b = np.asarray(channel) % n_bins
    for D in stacks:  # a few frames
        _, H, W = D.shape
        anchors = np.stack([rng.integers(0, W, n_anchors), rng.integers(H // 4, H, n_anchors)], 1)
        for s in range(0, len(dx), chunk):  # batches of points
            sl = slice(s, s + chunk)
            d = point_distances(D, anchors, dx[sl], dy[sl], b[sl], tau)
            hits[sl] += (d <= delta).sum(axis=0)
        n += n_anchors
    return (hits + 1.0) / (n + 2.0)
