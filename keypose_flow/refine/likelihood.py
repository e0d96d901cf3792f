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

**Shared per-frame tables.** A track's refinement builds one :class:`PixelLikelihood` per window, for
every candidate chain, and the chain choice scores whole sequences on the same frames again
(:mod:`.evidence`): the same frame's colour bins and background log density were computed up to eight
times per run. Both tables are elementwise functions of the frame's (and its background's) kept pixels,
so :class:`PixelLikelihood` keeps them per frame in a bounded least-recently-used store
(:data:`FRAME_TABLES`) keyed by a digest of those pixels and the settings: a frame seen before gets the
same arrays back (bit for bit what a fresh computation gives), whichever window, chain or caller asks.
"""
from __future__ import annotations

import hashlib
import os
import threading
import weakref
from collections import OrderedDict

import numpy as np

from .appearance import channel_ranges, convert_colour, quantise

__all__ = ["PixelLikelihood", "histogram_log_density", "background_log_density", "estimate_sigma",
           "FrameTables", "FRAME_TABLES", "release_tables"]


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


class FrameTables:
    """A bounded least-recently-used store of per-frame tables, keyed by content.

    Each entry is a tuple of arrays (or None) computed from one frame: here its colour bins
    ``q (h, w) int32`` and, with a background model, its background log density ``log_out (h, w)
    float32`` (None without one); :class:`~.edges.EdgeMaps` keeps its distance tables in a store of its
    own. The key is a BLAKE2b digest of the frame's pixels (and its background's), their shape and the
    settings that enter the tables (here colour space, bins, sigma, outlier). Entries are read-only.
    Safe to share between threads.

    Parameters
    ----------
    max_bytes : int
        Entries are dropped, least recently used first, once their arrays hold more than this many
        bytes (default 64 MB: ~400 frames of 320 x 240 at stride 2). 0 disables the store.
    """

    def __init__(self, max_bytes: int = 64 << 20):
        self.max_bytes = int(max_bytes)
        self._d: OrderedDict = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0
        _STORES.add(self)

    @staticmethod
    def key(sub: np.ndarray, bsub: np.ndarray | None, settings: tuple) -> bytes:
        """Key of one frame's kept pixels ``sub (h, w, 3)`` (and background ``bsub``) under ``settings``."""
        h = hashlib.blake2b(digest_size=20)
        h.update(repr((sub.shape, None if bsub is None else bsub.shape, settings)).encode())
        h.update(np.ascontiguousarray(sub).data)
        if bsub is not None:
            h.update(np.ascontiguousarray(bsub).data)
        return h.digest()

    def get(self, key: bytes):
        """The arrays stored under ``key``, or None (always None when the store is off)."""
        if self.max_bytes <= 0:
            return None
        with self._lock:
            v = self._d.get(key)
            if v is None:
                self.misses += 1
                return None
            self._d.move_to_end(key)
            self.hits += 1
            return v

    @staticmethod
    def _size(arrays) -> int:
        return sum(a.nbytes for a in arrays if a is not None)

    def put(self, key: bytes, *arrays: np.ndarray | None) -> None:
        """Store ``arrays`` (made read-only) under ``key``, dropping the least recently used entries."""
        size = self._size(arrays)
        if size > self.max_bytes:
            return
        for a in arrays:
            if a is not None:
                a.setflags(write=False)
        with self._lock:
            if key in self._d:
                return
            self._d[key] = tuple(arrays)
            self._bytes += size
            while self._bytes > self.max_bytes and self._d:
                _, old = self._d.popitem(last=False)
                self._bytes -= self._size(old)

    def clear(self) -> None:
        with self._lock:
            self._d.clear()
            self._bytes = 0
            self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self._d)


#: every store, so that a forked child gets fresh locks (a lock held by another thread at the fork would stay
#: locked in the child; :mod:`.screen_parallel` forks its workers)
_STORES: "weakref.WeakSet[FrameTables]" = weakref.WeakSet()


def _fresh_locks() -> None:
    for store in list(_STORES):
        store._lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_fresh_locks)


def release_tables() -> None:
    """Empty every per-frame table store (:data:`FRAME_TABLES`, the edge term's): a refiner stage calls it
    when it is done, so that the tables (up to the stores' bounds, 64 + 96 MB) do not stay in memory for
    the rest of a run. Only the time to rebuild them is lost; values never depend on the stores."""
    for store in list(_STORES):
        store.clear()

#: the store :class:`PixelLikelihood` uses (``FRAME_TABLES.max_bytes = 0`` turns sharing off)
FRAME_TABLES = FrameTables()


#: frames whose tables :func:`_frame_tables` computes in one batch
TABLE_BATCH = 32


def _frame_tables(sub: np.ndarray, bsub: np.ndarray | None, b: int, space: str, sigma: float, outlier: float,
                  store: FrameTables | None) -> tuple[np.ndarray, np.ndarray | None]:
    """``q (n, h, w) int32`` and ``log_out (n, h, w) float32`` (None without ``bsub``) of the kept pixels
    ``sub (n, h, w, 3)``: frames found in ``store`` are reused, the others computed in one batch."""
    n = len(sub)
    settings = (space, int(b), float(sigma), float(outlier)) if bsub is not None else (space, int(b))
    if store is None or store.max_bytes <= 0 or n == 0:
        q = quantise(sub, b, space)            # int32 already
        return q, (background_log_density(sub, bsub, space, sigma, outlier) if bsub is not None else None)
    keys = [store.key(sub[t], None if bsub is None else bsub[t], settings) for t in range(n)]
    got = [store.get(k) for k in keys]
    miss = [t for t in range(n) if got[t] is None]
    # the missing frames in batches of TABLE_BATCH (per-pixel arithmetic: the same values in any batch; a
    # batch of 180 frames took 9x the CPU of the same frames in batches of 32, its float temporaries
    # outgrowing the caches)
    for c in range(0, len(miss), TABLE_BATCH):
        part = miss[c:c + TABLE_BATCH]
        qm = quantise(sub[part], b, space)
        lm = background_log_density(sub[part], bsub[part], space, sigma, outlier) if bsub is not None else None
        for i, t in enumerate(part):
            got[t] = (np.ascontiguousarray(qm[i]), None if lm is None else np.ascontiguousarray(lm[i]))
            store.put(keys[t], *got[t])
    q = np.stack([g[0] for g in got])
    return q, (np.stack([g[1] for g in got]) if bsub is not None else None)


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
    tables : FrameTables, optional
        Where the per-frame tables are shared (default :data:`FRAME_TABLES`; None: computed afresh). The
        values are the same either way.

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
                 sigma: float = 12.0, outlier: float = 0.05, stride: int = 1,
                 tables: FrameTables | None = FRAME_TABLES):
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
            self.q, self.log_out = _frame_tables(sub, bsub, b, space, sigma, outlier, tables)
        else:
            if background_hist is None:
                raise ValueError("PixelLikelihood: without backgrounds pass background_hist (the "
                                 "appearance artefact's 'background_hist')")
            self.sigma = float("nan")
            self.q, _ = _frame_tables(sub, None, b, space, 0.0, 0.0, tables)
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
        nz = packed.body_nonzero() if nz is None else nz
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
