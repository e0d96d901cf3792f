"""Smooth random signals (camera wobble, lighting drift) and small smoothing helpers."""
from __future__ import annotations

import numpy as np

__all__ = ["smooth_noise", "smooth", "as_rng"]


def as_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    """A ``numpy.random.Generator`` from a generator or an integer seed (``None`` is refused)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        raise ValueError("a numpy Generator or an integer seed is required (no global randomness)")
    return np.random.default_rng(int(rng))


def smooth_noise(n: int, dims: int, correlation: float, rng: np.random.Generator) -> np.ndarray:
    """Band-limited Gaussian noise with unit standard deviation.

    Parameters
    ----------
    n : int
        Number of samples (frames).
    dims : int
        Number of independent channels.
    correlation : float
        Correlation length in samples (standard deviation of the Gaussian low-pass filter).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray of shape (n, dims)
    """
    pad = int(4 * correlation) + 1
    w = rng.standard_normal((n + 2 * pad, dims))
    if correlation > 0:
        from scipy.ndimage import gaussian_filter1d  # lazy: scipy.ndimage costs 0.4 s to import
        w = gaussian_filter1d(w, correlation, axis=0, mode="wrap")
    # normalise by the spread of the whole filtered sequence (a short slice of a slow signal has a
    # tiny sample spread; dividing by it would blow the slice up)
    sd = w.std(axis=0, keepdims=True)
    return w[pad:pad + n] / np.where(sd > 1e-12, sd, 1.0)


def smooth(x: np.ndarray, sigma: float, axis: int = 0) -> np.ndarray:
    """Gaussian smoothing along ``axis`` (``sigma`` in samples, ends held by reflection)."""
    if sigma <= 0:
        return np.asarray(x, float).copy()
    from scipy.ndimage import gaussian_filter1d
    return gaussian_filter1d(np.asarray(x, float), sigma, axis=axis, mode="nearest")
