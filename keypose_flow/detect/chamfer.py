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

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["PointSet", "build_point_set", "Matches", "FramePlanes", "padding_for", "prepare_frame",
           "split_stack", "coarse_distance", "refine_candidates", "match_frames", "match_stack",
           "dense_distance", "CoarseGroups", "coarse_groups"]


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


@dataclass(frozen=True)
class FramePlanes:
    """One frame's distance images, padded and decimated for the coarse pass.

    A frame is prepared once and then serves as slot t−1, t and t+1 of its neighbours' matches.

    Attributes
    ----------
    padded : ndarray of shape (n_bins, Hp, Wp), float32
        Distance images padded with ``tau``; image pixel (0, 0) is at ``origin``.
    planes : list of ndarray
        ``planes[(b * s + py) * s + px] = padded[b, py::s, px::s]`` (contiguous), s = stride.
    origin : (oy, ox)
    image_shape : (H, W)
    stride : int
    flat : ndarray of shape (n_bins * s * s * Hq * Wq,), float32, optional
        All planes one after the other in one buffer (``planes`` are views of it): the coarse pass
        reads each template point's window as one contiguous run of it (:func:`coarse_distance`).
        None: :func:`coarse_distance` slices ``planes`` instead (same values).
    """

    padded: np.ndarray
    planes: list
    origin: tuple[int, int]
    image_shape: tuple[int, int]
    stride: int
    flat: np.ndarray | None = None


def padding_for(points: PointSet, stride: int) -> tuple[int, int, int, int]:
    """Padding (top, bottom, left, right) in pixels that lets every anchor look every point up."""
    dx0, dx1, dy0, dy1 = points.extent()
    r = stride // 2 + 1
    return max(0, -dy0) + r, max(0, dy1) + r + stride, max(0, -dx0) + r, max(0, dx1) + r + stride


def prepare_frame(D: np.ndarray, padding: tuple[int, int, int, int], tau: float, stride: int,
                  window: tuple[int, int, int, int] | None = None) -> FramePlanes:
    """Pad one frame's distance images with ``tau`` and decimate them by ``stride``.

    Parameters
    ----------
    D : ndarray of shape (n_bins, H, W)
        Truncated oriented distance images, pixels.
    padding : from :func:`padding_for`
    tau : float
    stride : int
    window : (x0, y0, x1, y1), optional
        Only anchors in this window of the frame (pixels, x1 and y1 exclusive); its anchors look their
        template points up in the frame's own distance images (``tau`` outside the frame only), so every
        match inside the window scores exactly as in the whole frame. Default: the whole frame.

    Returns
    -------
    FramePlanes
        Anchor (0, 0) of the planes is pixel (x0, y0) of the frame.
    """
    nb, H, W = D.shape
    x0, y0, x1, y1 = (0, 0, W, H) if window is None else (int(a) for a in window)
    top, bottom, left, right = padding
    s = int(stride)
    h, w = y1 - y0, x1 - x0
    Hp = top + h + bottom
    Wp = left + w + right
    Hp += (-Hp) % s
    Wp += (-Wp) % s
    padded = np.full((nb, Hp, Wp), tau, np.float32)
    r0, c0 = y0 - top, x0 - left              # frame pixel of padded[:, 0, 0]
    ra, rb = max(r0, 0), min(r0 + Hp, H)
    ca, cb = max(c0, 0), min(c0 + Wp, W)
    if rb > ra and cb > ca:
        padded[:, ra - r0:rb - r0, ca - c0:cb - c0] = D[:, ra:rb, ca:cb]
    if s == 1:
        planes = [padded[b] for b in range(nb)]
        flat = padded.reshape(-1)
    else:
        dec = np.ascontiguousarray(
            padded.reshape(nb, Hp // s, s, Wp // s, s).transpose(0, 2, 4, 1, 3))
        planes = [dec[b, py, px] for b in range(nb) for py in range(s) for px in range(s)]
        flat = dec.reshape(-1)
    return FramePlanes(padded, planes, (top, left), (h, w), s, flat)


def split_stack(stack: np.ndarray, points: PointSet, tau: float, stride: int
                ) -> list[FramePlanes]:
    """Prepare a (3 · n_bins, H, W) channel stack as three :class:`FramePlanes` (slots)."""
    n_slots = 3
    nb = points.n_channels // n_slots
    pad = padding_for(points, stride)
    return [prepare_frame(stack[k * nb:(k + 1) * nb], pad, tau, stride) for k in range(n_slots)]


def coarse_distance(frames: list[FramePlanes], points: PointSet,
                    templates: np.ndarray | None = None) -> np.ndarray:
    """Coarse distance maps of templates on the anchor grid ``(stride * iy, stride * ix)``.

    Each template's map is a sum over its coarse points of a weighted window of one decimated plane,
    accumulated point by point in the template's order (``acc = w * window + acc`` in float32). With
    the frames' ``flat`` buffers, the accumulator has the planes' row length ``Wq``, so a window is one
    contiguous run of a plane (one ``cv2.scaleAdd`` over ``(ny - 1) * Wq + nx`` values: no per-row
    work; the columns beyond ``nx`` are scratch and dropped); the values are the same as when each
    (ny, nx) window is sliced out (:func:`_coarse_distance_sliced`, the path of frames without
    ``flat``; tests/detect/test_core.py).

    Parameters
    ----------
    frames : list of 3 FramePlanes
        Slots t−1, t, t+1 (same stride and padding).
    points : PointSet
    templates : ndarray of int, optional
        Subset of templates (default all).

    Returns
    -------
    ndarray of shape (n, ceil(H / stride), ceil(W / stride)), float32
        Weighted mean distance of the coarse points, pixels.
    """
    if any(f.flat is None for f in frames):
        return _coarse_distance_sliced(frames, points, templates)
    f0 = frames[0]
    s = f0.stride
    H, W = f0.image_shape
    ny, nx = -(-H // s), -(-W // s)
    oy, ox = f0.origin
    nb = len(f0.padded)
    Hq, Wq = f0.planes[0].shape
    if templates is None:
        templates = np.arange(points.n_templates)
    templates = np.asarray(templates, np.int64)
    # the coarse points of the chosen templates, template by template, in each template's order
    # (differences of a cumulative sum: exact for a template without coarse points, where reduceat is not)
    counts = np.diff(np.concatenate([[0], np.cumsum(points.coarse, dtype=np.int64)])[points.start])[templates]
    q = np.flatnonzero(points.coarse)
    first = np.searchsorted(q, points.start[templates])
    idx, _ = _ragged_index(first, counts)
    q = q[idx]
    r = oy + points.dy[q].astype(np.int64)
    c = ox + points.dx[q].astype(np.int64)
    slot, b = np.divmod(points.channel[q].astype(np.int64), nb)
    # start of the point's window in its frame's flat buffer: plane, then row r // s, column c // s
    off = (((b * s + r % s) * s + c % s) * Hq + r // s) * Wq + c // s
    wc = points.coarse_weights()[q]
    bounds = np.concatenate([[0], np.cumsum(counts)]).tolist()
    slot_l, off_l, w_l = slot.tolist(), off.tolist(), wc.tolist()
    bufs = [f.flat for f in frames]
    L = (ny - 1) * Wq + nx
    # one spare row of +inf under each map lets _local_minima erode all maps in one call
    buf = np.zeros((len(templates), ny + 1, nx), np.float32)
    buf[:, ny] = np.inf
    out = buf[:, :ny]
    acc = np.zeros(ny * Wq, np.float32)
    run = acc[:L]
    grid = acc.reshape(ny, Wq)[:, :nx]
    for i in range(len(templates)):
        lo, hi = bounds[i], bounds[i + 1]
        run[:] = 0.0
        for sl, o, wk in zip(slot_l[lo:hi], off_l[lo:hi], w_l[lo:hi]):
            # over template points only: one contiguous multiply-add each
            cv2.scaleAdd(bufs[sl][o:o + L], wk, run, dst=run)
        out[i] = grid
    return out


def _coarse_distance_sliced(frames: list[FramePlanes], points: PointSet,
                            templates: np.ndarray | None = None) -> np.ndarray:
    """:func:`coarse_distance` with each (ny, nx) window sliced out of its plane (frames without a
    ``flat`` buffer; the reference its contiguous form is tested against)."""
    f0 = frames[0]
    s = f0.stride
    H, W = f0.image_shape
    ny, nx = -(-H // s), -(-W // s)
    oy, ox = f0.origin
    nb = len(f0.padded)
    allp = [p for f in frames for p in f.planes]
    if templates is None:
        templates = np.arange(points.n_templates)
    wc = points.coarse_weights()
    sel = points.coarse
    r = oy + points.dy
    c = ox + points.dx
    slot, b = np.divmod(points.channel, nb)
    plane = ((slot * nb + b) * s + r % s) * s + c % s
    buf = np.zeros((len(templates), ny + 1, nx), np.float32)
    buf[:, ny] = np.inf
    out = buf[:, :ny]
    for i, t in enumerate(templates):
        acc = out[i]
        lo, hi = points.start[t], points.start[t + 1]
        m = sel[lo:hi]
        for pk, r0, c0, wk in zip(plane[lo:hi][m].tolist(), (r[lo:hi][m] // s).tolist(),
                                  (c[lo:hi][m] // s).tolist(), wc[lo:hi][m].tolist()):
            # over template points only: one whole-grid multiply-add each
            cv2.scaleAdd(allp[pk][r0:r0 + ny, c0:c0 + nx], wk, acc, dst=acc)
    return out


def _ragged_index(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated ``arange(starts[i], starts[i] + counts[i])`` and the owner i of each entry."""
    owner = np.repeat(np.arange(len(counts)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + np.arange(int(counts.sum())) - first, owner


def _point_layout(frames: list[FramePlanes], points: PointSet, template: np.ndarray) -> list:
    """Per slot, the candidates' points that read it: ``(k, q, owner_first, first, row, col)``
    (slot k; point indices q; the owner of each contiguous run of one candidate's points and the
    run's start; the points' row and column offsets in the padded frame). Depends only on the
    templates, so :func:`refine_candidates` computes it once for all its search steps."""
    counts = np.diff(points.start)[template]
    q, owner = _ragged_index(points.start[template], counts)
    f0 = frames[0]
    nb = f0.padded.shape[0]
    slot, b = np.divmod(points.channel[q].astype(np.int64), nb)
    out = []
    for k in range(len(frames)):  # over the three slots
        sel = np.flatnonzero(slot == k)
        if len(sel) == 0:
            continue
        os_ = owner[sel]
        # each candidate's points are contiguous: sum them in order (as a bincount would)
        first = np.flatnonzero(np.r_[True, os_[1:] != os_[:-1]])
        out.append((k, q[sel], os_, first, b[sel] * f0.padded.shape[1] + f0.origin[0] + points.dy[q[sel]],
                    f0.origin[1] + points.dx[q[sel]].astype(np.int64)))
    return out


def _distances_at(frames: list[FramePlanes], points: PointSet, template: np.ndarray,
                  x: np.ndarray, y: np.ndarray, oyy: np.ndarray, oxx: np.ndarray,
                  layout: list | None = None) -> np.ndarray:
    """Full-point distance of candidate i at anchor (x_i + oxx_j, y_i + oyy_j), shape (M, J).

    ``layout``: :func:`_point_layout` of the same frames, points and templates (computed if None).
    """
    if layout is None:
        layout = _point_layout(frames, points, template)
    f0 = frames[0]
    Wp = f0.padded.shape[2]
    off = (np.asarray(oyy, np.int64) * Wp + np.asarray(oxx, np.int64))[None, :]
    M, J = len(template), len(oyy)
    d = np.zeros((M, J))
    for k, q, os_, first, row, col in layout:
        # flat index of every point at the candidate's anchor, plus one offset per searched anchor
        base = (row + y[os_]) * Wp + col + x[os_]
        vals = frames[k].padded.reshape(-1)[base[:, None] + off]
        vals *= points.weight[q][:, None]
        d[os_[first]] += np.add.reduceat(vals.astype(np.float64), first, axis=0)
    return d


def refine_candidates(frames: list[FramePlanes], points: PointSet, template: np.ndarray,
                      x: np.ndarray, y: np.ndarray, radius: int) -> Matches:
    """Full-point distance of candidates, minimised over anchors within ``radius`` pixels.

    The search is a (2r+1)² grid for ``radius <= 1``; for larger radii, a coarse 3×3 grid of step
    ``radius − 1`` pixels and then the 3×3 pixels around its best point.
    Refined anchors stay inside the image.

    Parameters
    ----------
    frames : list of 3 FramePlanes
    points : PointSet
    template, x, y : ndarray of shape (M,), int
        Candidate templates and anchor pixels.
    radius : int
        Search half-width, pixels.

    Returns
    -------
    Matches
    """
    template = np.asarray(template, np.int64)
    x = np.asarray(x, np.int64)
    y = np.asarray(y, np.int64)
    if len(template) == 0:
        e = np.zeros(0, np.int64)
        return Matches(e, e, e, np.zeros(0))
    H, W = frames[0].image_shape
    m = np.arange(len(template))
    steps = [radius] if radius <= 1 else [max(radius - 1, 1), 1]
    if radius <= 0:
        steps = [0]
    layout = _point_layout(frames, points, template)
    for st in steps:
        off = np.array([-st, 0, st]) if st > 0 else np.array([0])
        oyy, oxx = np.meshgrid(off, off, indexing="ij")
        oyy, oxx = oyy.ravel(), oxx.ravel()
        d = _distances_at(frames, points, template, x, y, oyy, oxx, layout)
        yy = y[:, None] + oyy[None, :]
        xx = x[:, None] + oxx[None, :]
        d = np.where((yy >= 0) & (yy < H) & (xx >= 0) & (xx < W), d, np.inf)
        best = np.argmin(d, axis=1)
        x, y, dist = xx[m, best], yy[m, best], d[m, best]
    return Matches(template, x, y, dist.astype(np.float64))


#: up to this many minima per map, :func:`_local_minima` takes them by repeated argmin
_ARGMIN_K = 4


def _local_minima(maps: np.ndarray, per_template: int, max_distance: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``per_template`` best 3×3 local minima of each map below ``max_distance``.

    Returns template, row, column and value of each kept minimum, ordered by template then value
    (equal values in raster order).
    """
    n, ny, nx = maps.shape
    # one 3×3 erosion over the maps tiled vertically, separated by rows of +inf
    base = maps.base if (maps.base is not None and maps.base.shape == (n, ny + 1, nx)) else None
    if base is None:
        base = np.full((n, ny + 1, nx), np.inf, np.float32)
        base[:, :ny] = maps
    mn = cv2.erode(base.reshape(n * (ny + 1), nx), np.ones((3, 3), np.uint8),
                   borderType=cv2.BORDER_CONSTANT, borderValue=float(np.inf))
    mn = mn.reshape(n, ny + 1, nx)[:, :ny]
    cand = np.where((maps < max_distance) & (maps <= mn), maps, np.inf).reshape(n, ny * nx)
    k = min(per_template, ny * nx)
    if k <= 0:
        e = np.zeros(0, np.int64)
        return e, e, e, np.zeros(0, np.float32)
    if k <= _ARGMIN_K:
        # k passes of argmin: its first occurrence of the smallest value is the (value, raster
        # position) order of the sort below, at a fraction of the cost of a partition of every map
        rows = np.arange(n)
        t, flat, v = np.empty((n, k), np.int64), np.empty((n, k), np.int64), np.empty((n, k), cand.dtype)
        for j in range(k):
            i = np.argmin(cand, axis=1)
            t[:, j], flat[:, j], v[:, j] = rows, i, cand[rows, i]
            if j + 1 < k:
                cand[rows, i] = np.inf
        t, flat, v = t.ravel(), flat.ravel(), v.ravel()
        ok = np.isfinite(v)    # a map with fewer minima: its later passes found only +inf
        iy, ix = np.divmod(flat[ok], nx)
        return t[ok], iy, ix, v[ok]
    # the k-th smallest value of each map bounds its kept minima; ties at the bound are all
    # gathered and then ordered exactly (value, then raster position)
    kth = np.partition(cand, k - 1, axis=1)[:, k - 1]
    t, flat = np.nonzero((cand <= kth[:, None]) & np.isfinite(cand))
    v = cand[t, flat]
    order = np.lexsort((flat, v, t))
    t, flat, v = t[order], flat[order], v[order]
    rank = np.arange(len(t)) - np.searchsorted(t, t, side="left")
    keep = rank < per_template
    iy, ix = np.divmod(flat[keep], nx)
    return t[keep], iy, ix, v[keep]


@dataclass(frozen=True)
class CoarseGroups:
    """A coarse pass shared by groups of similar templates (see :func:`coarse_groups`).

    Attributes
    ----------
    points : PointSet
        One pseudo-template per group: the union of a share of each member's coarse points, all
        marked coarse, weights summing to 1 per group.
    member_start, member_index : ndarray of shape (n_groups + 1,) and (N,), int64
        The templates of group g are ``member_index[member_start[g]:member_start[g + 1]]``.
    member_coarse : PointSet
        Every template's own coarse points with its coarse weights (to score a template at the
        group's candidate anchors exactly as its own coarse map would).
    """

    points: PointSet
    member_start: np.ndarray
    member_index: np.ndarray
    member_coarse: PointSet

    @property
    def n_groups(self) -> int:
        return len(self.member_start) - 1


def coarse_groups(points: PointSet, group: np.ndarray, per_member: int | None = None) -> CoarseGroups:
    """Share one coarse pass among templates that differ only by training sample.

    Group g's pseudo-template takes, from its j-th of m members, every m-th of that member's coarse
    points starting at the j-th (so the members' points interleave along their contours), weighted by
    the member's coarse weights and renormalised to sum 1: its distance is close to the mean of the
    members' coarse distances, for about 1/m of the work. :func:`match_frames` then scores every member
    with its own coarse points at the group's coarse minima, keeps each member's best ones and refines
    them.

    Parameters
    ----------
    points : PointSet
    group : ndarray of shape (N,) int
        Group of each template (e.g. key posture, view and scale: templates of the same window).
    per_member : int, optional
        Coarse points taken from each member (spread over its coarse points); default its number of
        coarse points divided by the group's size (rounded up), so a group costs one template.

    Returns
    -------
    CoarseGroups
    """
    group = np.asarray(group)
    if group.shape != (points.n_templates,):
        raise ValueError(f"coarse_groups: need one group per template ({points.n_templates},), got "
                         f"{group.shape}")
    _, gid = np.unique(group, return_inverse=True)
    member_index = np.argsort(gid, kind="stable")
    counts = np.bincount(gid)
    member_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    wc = points.coarse_weights()
    take = []
    for g in range(len(counts)):           # over groups (tens to hundreds)
        mem = member_index[member_start[g]:member_start[g + 1]]
        m = len(mem)
        for j, t in enumerate(mem.tolist()):
            lo = points.start[t]
            ci = lo + np.flatnonzero(points.coarse[lo:points.start[t + 1]])
            k = -(-len(ci) // m) if per_member is None else min(int(per_member), len(ci))
            # k of the member's coarse points, evenly spread, shifted by j / m of a spacing
            pos = np.floor((np.arange(k) + (j + 0.5) / m) * len(ci) / max(k, 1)).astype(np.int64)
            take.append(ci[np.minimum(pos, len(ci) - 1)])
    idx = [np.concatenate(take[member_start[g]:member_start[g + 1]]) for g in range(len(counts))]
    w = [wc[i].astype(np.float64) for i in idx]
    gp = build_point_set([points.dx[i] for i in idx], [points.dy[i] for i in idx],
                         [points.channel[i] for i in idx],
                         [a if a.sum() > 0 else np.ones_like(a) for a in w], points.n_channels,
                         n_coarse=max(len(i) for i in idx))
    own = [np.flatnonzero(points.coarse[points.start[t]:points.start[t + 1]]) + points.start[t]
           for t in range(points.n_templates)]
    mc = build_point_set([points.dx[i] for i in own], [points.dy[i] for i in own],
                         [points.channel[i] for i in own],
                         [np.maximum(wc[i].astype(np.float64), 1e-12) for i in own], points.n_channels,
                         n_coarse=max(len(i) for i in own))
    return CoarseGroups(gp, member_start, member_index.astype(np.int64), mc)


def match_frames(frames: list[FramePlanes], points: PointSet, tau: float,
                 per_template: int = 2, max_candidates: int = 400,
                 coarse_max_distance: float | None = None,
                 groups: CoarseGroups | None = None, group_minima: int | None = None) -> Matches:
    """Match every template against prepared frames t−1, t, t+1, coarse to fine.

    Parameters
    ----------
    frames : list of 3 FramePlanes
        From :func:`prepare_frame` with the same padding and stride.
    points : PointSet
    tau : float
        Truncation distance, pixels.
    per_template : int
        Coarse local minima kept per template.
    max_candidates : int
        Cap on the candidates refined (the best coarse ones are kept).
    coarse_max_distance : float, optional
        Coarse minima at or above this distance are dropped (default ``0.9 * tau``).
    groups : CoarseGroups, optional
        One coarse pass per group (:func:`coarse_groups`): the ``group_minima`` best minima of a
        group's map are the candidate anchors of all its members; each member is scored there with its
        own coarse points and its ``per_template`` best anchors are refined. None: one coarse pass per
        template (its own ``per_template`` best minima).
    group_minima : int, optional
        Default ``2 * per_template``.

    Returns
    -------
    Matches
        One refined match per candidate (not yet suppressed).
    """
    if len(frames) * len(frames[0].padded) != points.n_channels:
        raise ValueError(f"match_frames: {len(frames)} frames × {len(frames[0].padded)} bins do "
                         f"not make the {points.n_channels} channels of the templates; build "
                         "both with the same n_bins")
    stride = frames[0].stride
    thr = 0.9 * tau if coarse_max_distance is None else coarse_max_distance
    if groups is None:
        maps = coarse_distance(frames, points)
        t, iy, ix, val = _local_minima(maps, per_template, thr)
    else:
        if len(groups.member_index) != points.n_templates:
            raise ValueError(f"match_frames: the coarse groups cover {len(groups.member_index)} "
                             f"templates, the point set has {points.n_templates}; build them with "
                             "coarse_groups(points, ...) of the same bank")
        maps = coarse_distance(frames, groups.points)
        g, iy, ix, _ = _local_minima(maps, group_minima or 2 * per_template, thr)
        n_mem = np.diff(groups.member_start)[g]
        pos, owner = _ragged_index(groups.member_start[g], n_mem)
        t = groups.member_index[pos]
        iy, ix = iy[owner], ix[owner]
        # every member scored with its own coarse points at the group's minima: its best ones kept
        val = _distances_at(frames, groups.member_coarse, t, ix * stride, iy * stride,
                            np.zeros(1, np.int64), np.zeros(1, np.int64))[:, 0]
        ok = val < thr
        t, iy, ix, val = t[ok], iy[ok], ix[ok], val[ok]
        order = np.lexsort((iy * maps.shape[2] + ix, val, t))
        t, iy, ix, val = t[order], iy[order], ix[order], val[order]
        rank = np.arange(len(t)) - np.searchsorted(t, t, side="left")
        keep = rank < per_template
        t, iy, ix, val = t[keep], iy[keep], ix[keep], val[keep]
    if len(t) > max_candidates:
        keep = np.argpartition(val, max_candidates - 1)[:max_candidates]
        t, iy, ix = t[keep], iy[keep], ix[keep]
    return refine_candidates(frames, points, t, ix * stride, iy * stride, stride // 2)


def match_stack(stack: np.ndarray, points: PointSet, tau: float, stride: int = 4,
                per_template: int = 2, max_candidates: int = 400,
                coarse_max_distance: float | None = None) -> Matches:
    """:func:`match_frames` on a (3 · n_bins, H, W) channel stack (frames t−1, t, t+1)."""
    if stack.shape[0] != points.n_channels:
        raise ValueError(f"match_stack: stack has {stack.shape[0]} channels, the templates need "
                         f"{points.n_channels} (3 frames × n_bins); build both with the same n_bins")
    return match_frames(split_stack(stack, points, tau, stride), points, tau, per_template,
                        max_candidates, coarse_max_distance)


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
    full = PointSet(points.start, points.dx, points.dy, points.channel, points.weight,
                    np.ones_like(points.coarse), points.n_channels)
    return coarse_distance(split_stack(stack, points, tau, 1), full, templates)
