"""Weighted oriented chamfer matching of sparse spatio-temporal templates, coarse to fine.

A template is a set of contour points, each with an integer offset ``(dx, dy)`` from the template's
ground anchor (pixels), a *channel* ``slot * n_bins + bin`` (``slot`` 0, 1, 2 for frames t−1, t, t+1,
``bin`` the contour orientation bin) and a weight (the weights of one template sum to 1). Its
distance at anchor position (x, y) of frame t is

    d(x, y) = Σ_k w_k D_{slot_k}[bin_k](y + dy_k, x + dx_k)

where ``D_s`` are the truncated oriented distance transforms (:mod:`.distance`) of frame t − 1 + s:
a weighted mean distance in pixels, in [0, tau].

Matching is two-pass. The coarse pass evaluates a subset of each template's points (``coarse``) on
an anchor grid of stride ``stride`` for every template at once: for each template point one
whole-grid array addition of a shifted, decimated distance image (the loop runs over template points,
never over pixels or positions). The best local minima of every template's coarse map are refined
with all the points at every anchor within ``stride // 2`` pixels (a single vectorised gather).
:func:`dense_distance` is the exhaustive stride-1 baseline the benchmark compares against.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["PointSet", "build_point_set", "pad_stack", "coarse_distance", "refine_candidates", "match_stack",
           "dense_distance", "Matches"]


@dataclass(frozen=True)
class PointSet:
    """The contour points of a bank of templates, flattened, grouped by template.

    Attributes
    ----------
    start : ndarray of shape (N + 1,), int64
        Points of template i are ``start[i]:start[i + 1]``.
    dx, dy : ndarray of shape (P,), int32
        Offsets from the template's anchor, pixels (x right, y down).
    channel : ndarray of shape (P,), int32
        ``slot * n_bins + bin``.
    weight : ndarray of shape (P,), float32
        Sums to 1 over each template's points.
    coarse : ndarray of shape (P,), bool
        Points used by the coarse pass (each template's coarse weights are renormalised to sum 1).
    n_channels : int
        ``n_slots * n_bins``.
    """

    start: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    channel: np.ndarray
    weight: np.ndarray
    coarse: np.ndarray
    n_channels: int

    @property
    def n_templates(self) -> int:
        return len(self.start) - 1

    def template_index(self) -> np.ndarray:
        """Template of every point, shape (P,)."""
        return np.repeat(np.arange(self.n_templates), np.diff(self.start))

    def extent(self) -> tuple[int, int, int, int]:
        """``(dx_min, dx_max, dy_min, dy_max)`` over all points, pixels."""
        return (int(self.dx.min()), int(self.dx.max()), int(self.dy.min()), int(self.dy.max()))

    def coarse_weights(self) -> np.ndarray:
        """Coarse-pass weights: the weights of coarse points, renormalised per template, shape (P,)."""
        w = np.where(self.coarse, self.weight, 0.0)
        tot = np.add.reduceat(w, self.start[:-1]) if len(w) else np.zeros(0)
        tot = np.where(tot > 0, tot, 1.0)
        return (w / np.repeat(tot, np.diff(self.start))).astype(np.float32)


def build_point_set(dx: list, dy: list, channel: list, weight: list, n_channels: int,
                    n_coarse: int = 48) -> PointSet:
    """Flatten per-template point lists into a :class:`PointSet`.

    Parameters
    ----------
    dx, dy, channel, weight : lists of N arrays
        Per template: offsets from the anchor (pixels), channels and (unnormalised, >= 0) weights.
    n_channels : int
    n_coarse : int
        Points per template used by the coarse pass, spread evenly over the template's list
        (which should run along the contours, slot by slot).

    Returns
    -------
    PointSet
    """
    n = len(dx)
    if not (len(dy) == len(channel) == len(weight) == n):
        raise ValueError("build_point_set: dx, dy, channel and weight need one array per template")
    counts = np.array([len(a) for a in dx], np.int64)
    if n and counts.min() == 0:
        raise ValueError(f"build_point_set: template {int(np.argmin(counts))} has no points")
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    w = [np.asarray(a, np.float64) for a in weight]
    if any((a < 0).any() or a.sum() <= 0 for a in w):
        raise ValueError("build_point_set: weights must be >= 0 with a positive sum per template")
    coarse = np.zeros(int(start[-1]), bool)
    for i, c in enumerate(counts):
        k = np.floor((np.arange(min(n_coarse, c)) + 0.5) * c / min(n_coarse, c)).astype(np.int64)
        coarse[start[i] + k] = True
    cat = (lambda arrs, dt: np.concatenate([np.asarray(a, dt) for a in arrs]) if n
           else np.zeros(0, dt))
    return PointSet(start, cat(dx, np.int32), cat(dy, np.int32), cat(channel, np.int32),
                    np.concatenate([a / a.sum() for a in w]).astype(np.float32) if n
                    else np.zeros(0, np.float32), coarse, int(n_channels))


@dataclass(frozen=True)
class Matches:
    """Refined matches of one frame: arrays of length M.

    Attributes
    ----------
    template : ndarray (M,), int
    x, y : ndarray (M,), int
        Anchor pixel (column, row).
    distance : ndarray (M,), float
        Weighted oriented chamfer distance, pixels.
    """

    template: np.ndarray
    x: np.ndarray
    y: np.ndarray
    distance: np.ndarray


def pad_stack(stack: np.ndarray, points: PointSet, tau: float, stride: int
              ) -> tuple[np.ndarray, tuple[int, int]]:
    """Pad the channel stack with ``tau`` so that every anchor of the image can be looked up.

    Parameters
    ----------
    stack : ndarray of shape (C, H, W)
        Distance images of the channels, pixels.
    points : PointSet
    tau : float
        Value outside the image (the truncation distance).
    stride : int
        Coarse stride; the padded size is rounded up to a multiple of it.

    Returns
    -------
    padded : ndarray of shape (C, Hp, Wp), float32
    origin : (oy, ox)
        Index in ``padded`` of image pixel (0, 0).
    """
    C, H, W = stack.shape
    dx0, dx1, dy0, dy1 = points.extent()
    r = stride // 2 + 1
    oy, ox = max(0, -dy0) + r, max(0, -dx0) + r
    Hp = oy + H + max(0, dy1) + r + stride
    Wp = ox + W + max(0, dx1) + r + stride
    Hp += (-Hp) % stride
    Wp += (-Wp) % stride
    padded = np.full((C, Hp, Wp), tau, np.float32)
    padded[:, oy:oy + H, ox:ox + W] = stack
    return padded, (oy, ox)


def coarse_distance(padded: np.ndarray, origin: tuple[int, int], image_shape: tuple[int, int],
                    points: PointSet, stride: int, templates: np.ndarray | None = None
                    ) -> np.ndarray:
    """Coarse distance maps of templates on the anchor grid ``(stride * iy, stride * ix)``.

    Parameters
    ----------
    padded, origin : from :func:`pad_stack`
    image_shape : (H, W)
    points : PointSet
    stride : int
    templates : ndarray of int, optional
        Subset of templates (default all).

    Returns
    -------
    ndarray of shape (n, ceil(H / stride), ceil(W / stride)), float32
        Weighted mean distance of the coarse points, pixels.
    """
    C, Hp, Wp = padded.shape
    s = int(stride)
    # planes[c, py, px] = padded[c, py::s, px::s], contiguous
    planes = np.ascontiguousarray(
        padded.reshape(C, Hp // s, s, Wp // s, s).transpose(0, 2, 4, 1, 3))
    H, W = image_shape
    ny, nx = -(-H // s), -(-W // s)
    oy, ox = origin
    if templates is None:
        templates = np.arange(points.n_templates)
    wc = points.coarse_weights()
    out = np.zeros((len(templates), ny, nx), np.float32)
    tmp = np.empty((ny, nx), np.float32)
    for i, t in enumerate(templates):
        acc = out[i]
        sl = slice(points.start[t], points.start[t + 1])
        sel = points.coarse[sl]
        r = (oy + points.dy[sl][sel]).tolist()
        c = (ox + points.dx[sl][sel]).tolist()
        ch = points.channel[sl][sel].tolist()
        w = wc[sl][sel].tolist()
        for rk, ck, chk, wk in zip(r, c, ch, w):  # over template points only
            r0, c0 = rk // s, ck // s
            np.multiply(planes[chk, rk % s, ck % s, r0:r0 + ny, c0:c0 + nx], wk, out=tmp)
            acc += tmp
    return out


def _ragged_index(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated ``arange(starts[i], starts[i] + counts[i])`` and the owner i of each entry."""
    owner = np.repeat(np.arange(len(counts)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + np.arange(int(counts.sum())) - first, owner


def refine_candidates(padded: np.ndarray, origin: tuple[int, int], points: PointSet,
                      template: np.ndarray, x: np.ndarray, y: np.ndarray, radius: int,
                      image_shape: tuple[int, int]) -> Matches:
    """Full-point distance of candidates, minimised over anchors within ``radius`` pixels.

    Parameters
    ----------
    padded, origin : from :func:`pad_stack`
    points : PointSet
    template, x, y : ndarray of shape (M,), int
        Candidate templates and anchor pixels.
    radius : int
        Search half-width, pixels (a (2r+1)² neighbourhood).
    image_shape : (H, W)
        Refined anchors are kept inside the image.

    Returns
    -------
    Matches
    """
    template = np.asarray(template, np.int64)
    if len(template) == 0:
        e = np.zeros(0, np.int64)
        return Matches(e, e, e, np.zeros(0))
    off = np.arange(-radius, radius + 1)
    oyy, oxx = np.meshgrid(off, off, indexing="ij")
    oyy, oxx = oyy.ravel(), oxx.ravel()
    counts = np.diff(points.start)[template]
    q, owner = _ragged_index(points.start[template], counts)
    rows = (origin[0] + y[owner] + points.dy[q])[:, None] + oyy[None, :]
    cols = (origin[1] + x[owner] + points.dx[q])[:, None] + oxx[None, :]
    C, Hp, Wp = padded.shape
    flat = padded.reshape(-1)
    idx = (points.channel[q].astype(np.int64)[:, None] * Hp + rows) * Wp + cols
    vals = flat[idx] * points.weight[q][:, None]
    first = np.cumsum(counts) - counts
    d = np.add.reduceat(vals, first, axis=0)  # (M, n_off)
    H, W = image_shape
    yy = y[:, None] + oyy[None, :]
    xx = x[:, None] + oxx[None, :]
    d = np.where((yy >= 0) & (yy < H) & (xx >= 0) & (xx < W), d, np.inf)
    best = np.argmin(d, axis=1)
    m = np.arange(len(template))
    return Matches(template, xx[m, best], yy[m, best], d[m, best].astype(np.float64))


def _local_minima(maps: np.ndarray, per_template: int, max_distance: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``per_template`` best 3×3 local minima of each map below ``max_distance``."""
    mn = ndimage.minimum_filter(maps, size=(1, 3, 3), mode="nearest")
    is_min = (maps <= mn) & (maps < max_distance)
    n, ny, nx = maps.shape
    val = np.where(is_min, maps, np.inf).reshape(n, -1)
    k = min(per_template, val.shape[1])
    part = np.argpartition(val, k - 1, axis=1)[:, :k]
    pv = np.take_along_axis(val, part, axis=1)
    keep = np.isfinite(pv)
    t = np.repeat(np.arange(n), k).reshape(n, k)[keep]
    flat = part[keep]
    return t, flat // nx, flat % nx, pv[keep]


def match_stack(stack: np.ndarray, points: PointSet, tau: float, stride: int = 4,
                per_template: int = 2, max_candidates: int = 400,
                coarse_max_distance: float | None = None) -> Matches:
    """Match every template against one frame's channel stack, coarse to fine.

    Parameters
    ----------
    stack : ndarray of shape (C, H, W)
        Truncated oriented distance images of frames t−1, t, t+1 (C = 3 × n_bins), pixels.
    points : PointSet
    tau : float
        Truncation distance, pixels.
    stride : int
        Coarse anchor stride, pixels (1 = exhaustive).
    per_template : int
        Coarse local minima kept per template.
    max_candidates : int
        Cap on the candidates refined (the best coarse ones are kept).
    coarse_max_distance : float, optional
        Coarse minima at or above this distance are dropped (default ``0.9 * tau``).

    Returns
    -------
    Matches
        One refined match per candidate (not yet suppressed).
    """
    if stack.shape[0] != points.n_channels:
        raise ValueError(f"match_stack: stack has {stack.shape[0]} channels, the templates need "
                         f"{points.n_channels} (3 frames × n_bins); build both with the same n_bins")
    H, W = stack.shape[1:]
    padded, origin = pad_stack(stack, points, tau, stride)
    maps = coarse_distance(padded, origin, (H, W), points, stride)
    thr = 0.9 * tau if coarse_max_distance is None else coarse_max_distance
    t, iy, ix, val = _local_minima(maps, per_template, thr)
    if len(t) > max_candidates:
        keep = np.argpartition(val, max_candidates - 1)[:max_candidates]
        t, iy, ix = t[keep], iy[keep], ix[keep]
    return refine_candidates(padded, origin, points, t, ix * stride, iy * stride,
                             stride // 2, (H, W))


def dense_distance(stack: np.ndarray, points: PointSet, tau: float,
                   templates: np.ndarray | None = None) -> np.ndarray:
    """Exhaustive baseline: every template's full-point distance at every anchor pixel.

    Parameters
    ----------
    stack : ndarray of shape (C, H, W)
    points : PointSet
    tau : float
    templates : ndarray of int, optional

    Returns
    -------
    ndarray of shape (n, H, W), float32
    """
    H, W = stack.shape[1:]
    padded, origin = pad_stack(stack, points, tau, 1)
    full = PointSet(points.start, points.dx, points.dy, points.channel, points.weight,
                    np.ones_like(points.coarse), points.n_channels)
    return coarse_distance(padded, origin, (H, W), full, 1, templates)
