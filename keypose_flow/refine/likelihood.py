"""Pixel likelihood of Eq. 9-10: part histograms inside the body, a Gaussian around the synthesised
background outside.

For a frame with colours ``c(x)`` and part labels ``l(x)`` rendered from a pose,

    log p(I | pose) = sum_{l(x) > 0} log h_{l(x)}(c(x)) + sum_{l(x) = 0} log g(c(x) | B(x))

with ``h_p`` the part's colour density (histogram probability / bin volume) and ``g`` a Gaussian of
standard deviation ``sigma`` (levels) around the background colour ``B(x)``, mixed with a uniform
outlier density (weight ``outlier``) so that a wrong background pixel costs a bounded amount. Without a
background model (``background/none``), ``g`` is the global background colour histogram.

Both terms are densities over the same colour space (levels**-3), so they compare. Since the sum over
all pixels of ``log g`` does not depend on the pose, we keep per frame only the *gain*

    G(pose) = sum_{l(x) > 0} [log h_{l(x)}(c(x)) - log g(c(x) | B(x))],

which needs the body pixels only: the refiner renders labels in the body's bounding box and gathers
two precomputed per-frame tables (the integer colour bin ``q(x)`` and ``log g(x)``). ``stride`` s > 1
keeps one pixel in s x s (label maps are then rendered at 1/s resolution) and weights it by s**2.
"""
from __future__ import annotations

import numpy as np

from .appearance import channel_ranges, convert_colour, quantise

__all__ = ["PixelLikelihood", "histogram_log_density", "background_log_density", "estimate_sigma"]


def histogram_log_density(hist: np.ndarray, space: str) -> np.ndarray:
    """Log colour density of histograms, (..., b, b, b) -> (..., b**3) float32, log(levels**-3)."""
    hist = np.asarray(hist, float)
    b = hist.shape[-1]
    bin_volume = np.prod(channel_ranges(space) / b)
    flat = hist.reshape(hist.shape[:-3] + (b ** 3,))
    return (np.log(np.maximum(flat, 1e-300)) - np.log(bin_volume)).astype(np.float32)


def background_log_density(frames: np.ndarray, backgrounds: np.ndarray, space: str = "hsv",
                           sigma: float = 12.0, outlier: float = 0.05) -> np.ndarray:
    """Log density of every pixel under the Gaussian background model (Eq. 10).

    Parameters
    ----------
    frames, backgrounds : ndarray of shape (n, H, W, 3), uint8 BGR
    space : {"hsv", "bgr"}
        Colour space of the comparison (hue differences wrap around).
    sigma : float
        Standard deviation per channel, levels.
    outlier : float
        Weight of the uniform density mixed in, in [0, 1).

    Returns
    -------
    ndarray of shape (n, H, W) float32
        ``log((1 - outlier) N(c; B, sigma^2 I) + outlier / prod(levels))``.
    """
    if sigma <= 0 or not 0.0 <= outlier < 1.0:
        raise ValueError(f"background_log_density: need sigma > 0 and 0 <= outlier < 1, got "
                         f"sigma={sigma}, outlier={outlier}")
    a = convert_colour(frames, space).astype(np.float32)
    bkg = convert_colour(backgrounds, space).astype(np.float32)
    d = a - bkg
    if space == "hsv":
        d[..., 0] = (d[..., 0] + 90.0) % 180.0 - 90.0
    d2 = (d * d).sum(axis=-1)
    log_g = -0.5 * d2 / sigma ** 2 - 3.0 * np.log(sigma * np.sqrt(2.0 * np.pi))
    log_u = -np.log(np.prod(channel_ranges(space)))
    if outlier == 0.0:
        return log_g.astype(np.float32)
    return np.logaddexp(np.log1p(-outlier) + log_g, np.log(outlier) + log_u).astype(np.float32)


def estimate_sigma(frames: np.ndarray, backgrounds: np.ndarray, space: str = "hsv",
                   lo: float = 6.0, hi: float = 30.0) -> float:
    """Robust per-channel spread of frame − background differences, levels.

    ``1.4826 * median(|d - median(d)|)`` over all pixels and channels (the person is a small
    minority of the pixels and barely moves the median), clipped to [lo, hi]. Hue differences wrap.
    """
    a = convert_colour(frames, space).astype(np.float32)
    b = convert_colour(backgrounds, space).astype(np.float32)
    d = a - b
    if space == "hsv":
        d[..., 0] = (d[..., 0] + 90.0) % 180.0 - 90.0
    d = d.reshape(-1, 3)
    mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
    return float(np.clip(1.4826 * mad.mean(), lo, hi))


class PixelLikelihood:
    """Precomputed per-frame tables for Eq. 9-10 over a window of frames.

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3), uint8 BGR
        The window's video frames.
    hist : ndarray of shape (P, b, b, b)
        Part colour probabilities (appearance artefact ``hist``).
    space : {"hsv", "bgr"}
        The histograms' colour space.
    backgrounds : ndarray of shape (n, H, W, 3) uint8 BGR, optional
        Synthesised background of every frame; None: no background model, the outside pixels take
        ``background_hist``.
    background_hist : ndarray of shape (b, b, b), optional
        Required when ``backgrounds`` is None.
    sigma, outlier : float
        See :func:`background_log_density`; ``sigma <= 0`` estimates it from the window
        (:func:`estimate_sigma`, stored as ``self.sigma``).
    stride : int
        Keep one pixel in ``stride x stride`` (see module doc).

    Attributes
    ----------
    q : ndarray of shape (n, h, w) int32
        Colour bin of every kept pixel (h = ceil(H / stride)).
    log_out : ndarray of shape (n, h, w) float32
        Log density of every kept pixel if it is outside the body.
    log_part : ndarray of shape (P, b**3) float32
        Log density of every colour bin for every part.
    weight : float
        ``stride**2``: pixels represented by one kept pixel.
    """

    def __init__(self, frames: np.ndarray, hist: np.ndarray, space: str,
                 backgrounds: np.ndarray | None = None, background_hist: np.ndarray | None = None,
                 sigma: float = 12.0, outlier: float = 0.05, stride: int = 1):
        frames = np.asarray(frames)
        if frames.ndim != 4:
            raise ValueError(f"PixelLikelihood: frames must be (n, H, W, 3) uint8 BGR, got {frames.shape}")
        s = int(stride)
        if s < 1:
            raise ValueError(f"PixelLikelihood: stride must be >= 1, got {stride}")
        hist = np.asarray(hist, float)
        b = hist.shape[-1]
        self.stride = s
        self.weight = float(s * s)
        self.space = space
        self.full_shape = frames.shape[1:3]
        sub = np.ascontiguousarray(frames[:, ::s, ::s])
        self.q = quantise(sub, b, space).astype(np.int32)
        self.log_part = histogram_log_density(hist, space)
        self._log_part_flat = np.ascontiguousarray(self.log_part.ravel())
        self._n_bins = self.log_part.shape[1]
        #: label l (1..P, uint8) -> offset (l - 1) * b**3 of its part's row in the flat log-density table
        self._label_offset = (np.arange(256, dtype=np.intp) - 1) * self._n_bins
        if backgrounds is not None:
            backgrounds = np.asarray(backgrounds)
            if backgrounds.shape != frames.shape:
                raise ValueError(f"PixelLikelihood: backgrounds {backgrounds.shape} must match frames "
                                 f"{frames.shape}")
            bsub = np.ascontiguousarray(backgrounds[:, ::s, ::s])
            if sigma <= 0:
                sigma = estimate_sigma(sub, bsub, space)
            self.sigma = float(sigma)
            self.log_out = background_log_density(sub, bsub, space, sigma, outlier)
        else:
            if background_hist is None:
                raise ValueError("PixelLikelihood: without backgrounds pass background_hist (the "
                                 "appearance artefact's 'background_hist')")
            self.sigma = float("nan")
            log_bh = histogram_log_density(background_hist, space)
            self.log_out = log_bh[self.q]
        self.shape = self.q.shape[1:]

    @property
    def n_frames(self) -> int:
        return self.q.shape[0]

    def gain(self, t: int, labels: np.ndarray, offset: tuple[int, int] = (0, 0)) -> float:
        """Log-likelihood gain of a label map over the all-background explanation.

        Parameters
        ----------
        t : int
            Frame index within the window.
        labels : ndarray of shape (h', w') uint8
            Part labels (0 background, p + 1 part p) at the kept-pixel resolution, covering
            ``[v0, v0 + h') x [u0, u0 + w')`` of the kept-pixel grid.
        offset : (u0, v0)
            Position of ``labels[0, 0]`` on the kept-pixel grid.

        Returns
        -------
        float
            ``weight * sum_{labels > 0} (log_part[l - 1, q] - log_out)``.
        """
        u0, v0 = offset
        hh, ww = labels.shape
        body = labels > 0
        lab = labels[body].astype(np.intp)
        if lab.size == 0:
            return 0.0
        q = self.q[t, v0:v0 + hh, u0:u0 + ww][body]
        part = self._log_part_flat[(lab - 1) * self._n_bins + q].sum(dtype=np.float64)
        out = self.log_out[t, v0:v0 + hh, u0:u0 + ww][body].sum(dtype=np.float64)
        return self.weight * float(part - out)

    def gains(self, packed, frame: np.ndarray, nz: np.ndarray | None = None) -> np.ndarray:
        """Gains of many label maps at once (one gather for all of them).

        Parameters
        ----------
        packed : PackedLabels
            Label maps of R items on the kept-pixel grid (:func:`keypose_flow.render.parts.render_labels_packed`;
            its ``body_pixels()``, ``item_of_row``, ``v_of_row`` and ``n_items`` are used).
        frame : ndarray of shape (R,) int
            Frame of the window each item shows (e.g. ``np.tile(np.arange(n), N)`` for N pose sets of
            the window's n frames).
        nz : ndarray of int, optional
            ``packed.body_nonzero()`` if the caller has it already.

        Returns
        -------
        ndarray of shape (R,) float64
            ``gain(frame[r], labels_r, offset_r)`` for every item (equal up to float summation order).
        """
        frame = np.asarray(frame, np.intp)
        R = packed.n_items
        if frame.shape != (R,):
            raise ValueError(f"PixelLikelihood.gains: frame must have one entry per item ({R},), got "
                             f"{frame.shape}")
        if R and (frame.min() < 0 or frame.max() >= self.n_frames):
            raise ValueError(f"PixelLikelihood.gains: frame indices must lie in [0, {self.n_frames})")
        flat = packed.canvas.ravel()
        nz = np.flatnonzero(flat) if nz is None else nz
        if nz.size == 0:
            return np.zeros(R)
        h, w = self.shape
        Wc = packed.canvas.shape[1]
        item_of_row = packed.item_of_row
        # flat table index of canvas pixel k on row r: k + shift[r] (its frame, image row and column)
        shift = ((frame[item_of_row] * h + packed.v_of_row) * w + packed.u0_of_row
                 - np.arange(len(item_of_row)) * Wc)
        row = nz // Wc
        idx = nz + shift[row]
        lab = packed.label_of(row, flat[nz])
        part = self._log_part_flat[self._label_offset[lab] + self.q.ravel()[idx]]
        d = part.astype(np.float64) - self.log_out.ravel()[idx]
        return self.weight * np.bincount(item_of_row[row], weights=d, minlength=R)

    def log_likelihood(self, t: int, labels: np.ndarray) -> float:
        """Full log-likelihood (Eq. 9-10) of a label map covering the whole kept-pixel grid."""
        if labels.shape != self.shape:
            raise ValueError(f"log_likelihood: labels must cover the kept grid {self.shape}, got "
                             f"{labels.shape}")
        return self.weight * float(self.log_out[t].sum(dtype=np.float64)) + self.gain(t, labels)
