"""Fast part-label rendering of tapered cylinders (painter's algorithm, OpenCV polygon fill).

A body is a set of P parts, each a tapered cylinder between two 3-D end points with a radius at each
end. Its image outline is approximated by the convex hull of the two projected end discs, filled with
sub-pixel precision and drawn far-to-near, so nearer parts cover farther ones. This is the inner loop
of template rendering and of the refiner's likelihood; the synthetic world uses its own z-buffered
renderer for exact self-occlusion.

Label maps are ``uint8`` with ``BACKGROUND = 0``; part ``p`` is drawn with value ``p + 1``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from itertools import repeat

from keypose_flow.lazy import cv2
import numpy as np

from ..camera import Camera

__all__ = ["BACKGROUND", "project_parts", "render_labels", "render_silhouette", "parts_bbox",
           "project_parts_many", "capsule_outlines", "render_labels_roi", "render_labels_many",
           "PackedLabels", "render_labels_packed", "project_parts_population"]

BACKGROUND = 0
_SHIFT = 4
_SCALE = 1 << _SHIFT
_N_CIRCLE = 12
_ANG = np.linspace(0.0, 2.0 * np.pi, _N_CIRCLE, endpoint=False)
_CIRCLE = np.stack([np.cos(_ANG), np.sin(_ANG)], axis=-1)  # (n, 2)


def project_parts(segments: np.ndarray, radii: np.ndarray, camera: Camera
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project part end points and radii into the image.

    Parameters
    ----------
    segments : ndarray of shape (P, 2, 3)
        End points of each part, world metres.
    radii : ndarray of shape (P, 2)
        Radius at each end, metres.
    camera : Camera

    Returns
    -------
    uv : ndarray of shape (P, 2, 2)
        Projected end points, pixels.
    r_px : ndarray of shape (P, 2)
        Projected radii, pixels (focal / depth scaling).
    depth : ndarray of shape (P,)
        Mean camera depth of each part, metres (for the drawing order).
    """
    uv, z = camera.project(segments)
    f = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
    zc = np.maximum(z, 1e-6)
    return uv, f * np.asarray(radii, float) / zc, z.mean(axis=1)


def _outlines(uv: np.ndarray, r_px: np.ndarray) -> np.ndarray:
    """Points on both end discs of every part: (P, 2n, 2) pixels."""
    pts = uv[:, :, None, :] + r_px[:, :, None, None] * _CIRCLE[None, None]
    return pts.reshape(uv.shape[0], -1, 2)


def render_labels(segments: np.ndarray, radii: np.ndarray, camera: Camera,
                  out: np.ndarray | None = None, offset: tuple[int, int] = (0, 0),
                  shape: tuple[int, int] | None = None) -> np.ndarray:
    """Render a part-label map.

    Parameters
    ----------
    segments : ndarray of shape (P, 2, 3)
        World end points, metres.
    radii : ndarray of shape (P, 2)
        Radii at the end points, metres.
    camera : Camera
    out : ndarray of shape (h, w), uint8, optional
        Buffer to draw into (cleared first). Its size sets the region rendered.
    offset : (u0, v0)
        Image pixel that ``out[0, 0]`` corresponds to: render only a region of interest.
    shape : (h, w), optional
        Size of the map when ``out`` is not given; defaults to the camera's image size.

    Returns
    -------
    labels : ndarray of shape (h, w), uint8
        0 = background, ``p + 1`` = part p. Parts behind the camera are skipped.
    """
    if out is None:
        h, w = shape if shape is not None else (camera.height, camera.width)
        out = np.zeros((h, w), np.uint8)
    else:
        out[...] = BACKGROUND
    uv, r_px, depth = project_parts(segments, radii, camera)
    pts = _outlines(uv, r_px) - np.asarray(offset, float)
    ok = np.isfinite(pts).all(axis=(1, 2)) & (depth > 1e-3)
    fixed = np.round(pts * _SCALE).astype(np.int32)
    for p in np.argsort(-depth):  # far to near
        if not ok[p]:
            continue
        hull = cv2.convexHull(fixed[p])
        cv2.fillConvexPoly(out, hull, int(p + 1), lineType=cv2.LINE_8, shift=_SHIFT)
    return out


def render_silhouette(segments: np.ndarray, radii: np.ndarray, camera: Camera,
                      shape: tuple[int, int] | None = None,
                      offset: tuple[int, int] = (0, 0)) -> np.ndarray:
    """Binary silhouette (h, w) bool of the parts (see :func:`render_labels`)."""
    return render_labels(segments, radii, camera, shape=shape, offset=offset) != BACKGROUND


def parts_bbox(segments: np.ndarray, radii: np.ndarray, camera: Camera, margin: int = 2
               ) -> tuple[int, int, int, int]:
    """Integer pixel box ``(u0, v0, u1, v1)`` (exclusive end) covering the projected parts, clipped
    to the image. Empty boxes have ``u1 <= u0`` or ``v1 <= v0``."""
    uv, r_px, depth = project_parts(segments, radii, camera)
    pts = _outlines(uv, r_px)[depth > 1e-3].reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) == 0:
        return 0, 0, 0, 0
    u0, v0 = np.floor(pts.min(axis=0)).astype(int) - margin
    u1, v1 = np.ceil(pts.max(axis=0)).astype(int) + margin + 1
    return (max(u0, 0), max(v0, 0), min(u1, camera.width), min(v1, camera.height))


# --- batched rendering for the refiner's inner loop -------------------------------------------------

def project_parts_many(segments: np.ndarray, radii: np.ndarray, KR: np.ndarray, Kt: np.ndarray,
                       focal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project the parts of many frames at once, each frame with its own camera.

    Parameters
    ----------
    segments : ndarray of shape (T, P, 2, 3)
        World end points, metres.
    radii : ndarray of shape (P, 2)
        Radii, metres.
    KR : ndarray of shape (T, 3, 3)
        ``K @ R`` per frame.
    Kt : ndarray of shape (T, 3)
        ``K @ t`` per frame.
    focal : ndarray of shape (T,)
        Focal length per frame, pixels (mean of fx, fy).

    Returns
    -------
    uv : ndarray of shape (T, P, 2, 2)
        Pixels; NaN behind the camera.
    r_px : ndarray of shape (T, P, 2)
        Radii in pixels.
    depth : ndarray of shape (T, P)
        Mean camera depth of each part, metres (<= 0: behind the camera).
    """
    T, P = segments.shape[:2]
    X = segments.reshape(T, P * 2, 3)
    h = np.matmul(X, np.swapaxes(KR, 1, 2)) + Kt[:, None, :]
    z = h[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = h[..., :2] / np.where(z > 1e-6, z, np.nan)[..., None]
        r_px = focal[:, None, None] * np.asarray(radii, float)[None] / np.maximum(z, 1e-6).reshape(T, P, 2)
    return uv.reshape(T, P, 2, 2), r_px, z.reshape(T, P, 2).mean(axis=-1)


def capsule_outlines(uv: np.ndarray, r_px: np.ndarray, n_arc: int = 6) -> np.ndarray:
    """Exact convex outlines (tangent hulls) of pairs of discs.

    Parameters
    ----------
    uv : ndarray of shape (..., 2, 2)
        Disc centres (end 0, end 1), pixels.
    r_px : ndarray of shape (..., 2)
        Disc radii, pixels.
    n_arc : int
        Points on each end's arc.

    Returns
    -------
    ndarray of shape (..., 2 * n_arc, 2)
        Convex polygon, vertices in angular order: the arc of end 1 between the two outer tangent
        points, then the arc of end 0. A disc containing the other degenerates gracefully.
    """
    c0, c1 = uv[..., 0, :], uv[..., 1, :]
    r0, r1 = r_px[..., 0], r_px[..., 1]
    d = c1 - c0
    L = np.hypot(d[..., 0], d[..., 1])
    th = np.arctan2(d[..., 1], d[..., 0])
    cg = np.clip((r0 - r1) / np.maximum(L, 1e-9), -1.0, 1.0)
    g = np.arccos(cg)                                      # (...,) in [0, pi]
    s = np.linspace(0.0, 1.0, n_arc)
    a1 = th[..., None] + (-g[..., None] + 2.0 * g[..., None] * s)            # front arc, end 1
    a0 = th[..., None] + (g[..., None] + (2.0 * np.pi - 2.0 * g[..., None]) * s)  # back arc, end 0
    p1 = c1[..., None, :] + r1[..., None, None] * np.stack([np.cos(a1), np.sin(a1)], axis=-1)
    p0 = c0[..., None, :] + r0[..., None, None] * np.stack([np.cos(a0), np.sin(a0)], axis=-1)
    return np.concatenate([p1, p0], axis=-2)


def render_labels_roi(outlines: np.ndarray, depth: np.ndarray, shape: tuple[int, int],
                      roi: tuple[int, int, int, int] | None = None
                      ) -> tuple[np.ndarray, tuple[int, int]]:
    """Render one frame's part labels only inside the parts' bounding box (or a given box).

    Parameters
    ----------
    outlines : ndarray of shape (P, n, 2)
        Convex outline of every part (:func:`capsule_outlines`), pixels; non-finite rows skipped.
    depth : ndarray of shape (P,)
        Camera depth of every part (drawing order far to near; <= 0 skipped).
    shape : (h, w)
        Image size: the box is clipped to it.
    roi : (u0, v0, u1, v1), optional
        Box to render (exclusive end); default the parts' bounding box.

    Returns
    -------
    labels : ndarray of shape (v1 - v0, u1 - u0) uint8
        0 = background, ``p + 1`` = part p; shape (0, 0) when nothing is visible.
    offset : (u0, v0)
        Image pixel of ``labels[0, 0]``.
    """
    h, w = shape
    ok = np.isfinite(outlines).all(axis=(1, 2)) & (depth > 1e-3)
    if not ok.any():
        return np.zeros((0, 0), np.uint8), (0, 0)
    if roi is None:
        pts = outlines[ok]
        lo = np.floor(pts.reshape(-1, 2).min(axis=0)).astype(int)
        hi = np.ceil(pts.reshape(-1, 2).max(axis=0)).astype(int) + 2
        u0, v0 = max(lo[0], 0), max(lo[1], 0)
        u1, v1 = min(hi[0], w), min(hi[1], h)
    else:
        u0, v0, u1, v1 = max(roi[0], 0), max(roi[1], 0), min(roi[2], w), min(roi[3], h)
    if u1 <= u0 or v1 <= v0:
        return np.zeros((0, 0), np.uint8), (0, 0)
    out = np.zeros((v1 - v0, u1 - u0), np.uint8)
    fixed = np.round((outlines - np.array([u0, v0], float)) * _SCALE)
    fixed = np.clip(np.nan_to_num(fixed), -(1 << 26), 1 << 26).astype(np.int32)
    for p in np.argsort(-depth):
        if ok[p]:
            cv2.fillConvexPoly(out, fixed[p], int(p + 1), lineType=cv2.LINE_8, shift=_SHIFT)
    return out, (u0, v0)


def render_labels_many(outlines: np.ndarray, depth: np.ndarray, shape: tuple[int, int]):
    """Render the part labels of many frames, each only inside its parts' bounding box.

    The per-frame work left in Python is one buffer and one ``cv2.fillConvexPoly`` per visible part;
    boxes, drawing orders and fixed-point vertices are computed for all frames at once.

    Parameters
    ----------
    outlines : ndarray of shape (T, P, n, 2)
        Convex part outlines, pixels (:func:`capsule_outlines`).
    depth : ndarray of shape (T, P)
        Part depths, metres.
    shape : (h, w)
        Image size.

    Yields
    ------
    labels : ndarray of shape (h', w') uint8
        Frame t's labels in its box ((0, 0) when nothing is visible).
    offset : (u0, v0)
        Image pixel of ``labels[0, 0]``.
    """
    h, w = shape
    T = outlines.shape[0]
    ok = np.isfinite(outlines).all(axis=(2, 3)) & (depth > 1e-3)          # (T, P)
    big = np.where(ok[..., None, None], outlines, np.nan)
    with np.errstate(invalid="ignore"), __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("ignore", RuntimeWarning)
        lo = np.nanmin(big, axis=(1, 2))
        hi = np.nanmax(big, axis=(1, 2))
    lo = np.nan_to_num(np.floor(lo), nan=0.0)
    hi = np.nan_to_num(np.ceil(hi) + 2, nan=0.0)
    u0 = np.clip(lo[:, 0], 0, w).astype(int)
    v0 = np.clip(lo[:, 1], 0, h).astype(int)
    u1 = np.clip(hi[:, 0], 0, w).astype(int)
    v1 = np.clip(hi[:, 1], 0, h).astype(int)
    origin = np.stack([u0, v0], axis=-1).astype(float)[:, None, None, :]
    fixed = np.round((np.nan_to_num(outlines) - origin) * _SCALE)
    fixed = np.clip(fixed, -(1 << 26), 1 << 26).astype(np.int32)
    order = np.argsort(-depth, axis=1)
    okl = ok.tolist()
    for t in range(T):
        if u1[t] <= u0[t] or v1[t] <= v0[t]:
            yield np.zeros((0, 0), np.uint8), (0, 0)
            continue
        out = np.zeros((v1[t] - v0[t], u1[t] - u0[t]), np.uint8)
        ft, okt = fixed[t], okl[t]
        for p in order[t].tolist():
            if okt[p]:
                cv2.fillConvexPoly(out, ft[p], p + 1, lineType=cv2.LINE_8, shift=_SHIFT)
        yield out, (int(u0[t]), int(v0[t]))


# --- packed rendering: many frames (a window, or a population of windows) in one canvas ---------------

def _nonzero(canvas: np.ndarray) -> np.ndarray:
    """``np.flatnonzero(canvas)`` of a uint8 canvas (the same indices): numpy's nonzero of a boolean array
    is several times faster than of a uint8 one, the comparison costs one cheap pass."""
    return np.flatnonzero(canvas.ravel() != 0)


@dataclass
class PackedLabels:
    """Part labels of R items (frames, or frames of many pose sets) packed into one canvas.

    Item r owns the canvas block ``canvas[row0[r]:row0[r] + (v1 - v0), :u1 - u0]`` where
    ``(u0, v0, u1, v1) = box[r]`` is its parts' bounding box clipped to the image (the box
    :func:`render_labels_many` renders; empty items own no rows). Canvas values are part labels
    (0 = background, ``p + 1`` = part p).

    With ``order`` set (``render_labels_packed(..., ranks=True)``) the canvas holds *depth ranks*
    instead: ``k + 1`` where part ``order[r, k]`` is the k-th farthest of item r, so that a larger value
    is nearer the camera (what the edge term's occluding contours need); :meth:`body_pixels`,
    :meth:`pixels` and :meth:`labels` still return part labels. With ``gap`` > 0 every block is
    followed by that many empty rows (owned by its item, showing image rows ``v1 ...``), so that no
    neighbourhood operation on the canvas sees two items' pixels side by side.

    Attributes
    ----------
    canvas : ndarray of shape (Hc, Wc) uint8
        Labels (or ranks); Hc is the sum of the blocks' heights (plus gaps), Wc the widest block.
    box : ndarray of shape (R, 4) int64
        ``(u0, v0, u1, v1)`` per item, image pixels, exclusive end.
    row0 : ndarray of shape (R,) int64
        Canvas row of each block's first row.
    item_of_row, v_of_row, u0_of_row : ndarray of shape (Hc,) int64
        Item owning each canvas row, the image row it shows, and the image column of its first pixel.
    order : ndarray of shape (R, P) int64, optional
        Far-to-near part order of every item when the canvas holds ranks; None when it holds labels.
    """

    canvas: np.ndarray
    box: np.ndarray
    row0: np.ndarray
    item_of_row: np.ndarray
    v_of_row: np.ndarray
    u0_of_row: np.ndarray
    order: np.ndarray | None = None

    @property
    def n_items(self) -> int:
        return int(self.box.shape[0])

    def label_of(self, row: np.ndarray, value: np.ndarray) -> np.ndarray:
        """Part labels (K,) uint8 of canvas values ``value`` (K,) > 0 seen on canvas rows ``row`` (K,)."""
        if self.order is None:
            return value
        P = self.order.shape[1]
        return (self.order.ravel()[self.item_of_row[row] * P + value.astype(np.intp) - 1] + 1).astype(np.uint8)

    def body_nonzero(self) -> np.ndarray:
        """Flat canvas indices (K,) of every body pixel, in canvas order."""
        return _nonzero(self.canvas)

    def body_pixels(self, nz: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Canvas row, image column and part label (K,) of every body pixel, in canvas order (``nz``:
        :meth:`body_nonzero`, if already computed)."""
        Wc = self.canvas.shape[1]
        flat = self.canvas.ravel()
        nz = _nonzero(self.canvas) if nz is None else nz
        row = nz // Wc
        u = self.u0_of_row[row] + (nz - row * Wc)
        return row, u, self.label_of(row, flat[nz])

    def pixels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every body pixel of every item: ``item, u, v, label`` (K,) (image column and row, part
        label ``p + 1``)."""
        row, u, lab = self.body_pixels()
        return self.item_of_row[row], u, self.v_of_row[row], lab

    def areas(self) -> np.ndarray:
        """Body pixels per item, (R,) int64 (at the canvas resolution)."""
        nz = _nonzero(self.canvas)
        return np.bincount(self.item_of_row[nz // self.canvas.shape[1]], minlength=self.n_items)

    def labels(self, r: int) -> tuple[np.ndarray, tuple[int, int]]:
        """Item r's label map and offset, as :func:`render_labels_many` yields them."""
        u0, v0, u1, v1 = (int(a) for a in self.box[r])
        if u1 <= u0 or v1 <= v0:
            return np.zeros((0, 0), np.uint8), (0, 0)
        r0 = int(self.row0[r])
        block = self.canvas[r0:r0 + v1 - v0, :u1 - u0]
        if self.order is not None:
            lut = np.zeros(self.order.shape[1] + 1, np.uint8)
            lut[1:] = self.order[r] + 1
            return lut[block], (u0, v0)
        return block.copy(), (u0, v0)


def render_labels_packed(outlines: np.ndarray, depth: np.ndarray, shape: tuple[int, int],
                         ranks: bool = False, gap: int = 0) -> PackedLabels:
    """Render the part labels of many items (frames) into one packed canvas.

    The painter's order is kept per item: parts are drawn far to near, a nearer part covers a
    farther one. Blocks are the boxes of :func:`render_labels_many` and every part is one
    ``cv2.fillConvexPoly`` into a view of its item's block (so the image border clips as the item's own
    buffer would), hence the labels are identical to :func:`render_labels_many`'s. What is saved is
    the per-frame work around the fills: one canvas, the fixed-point vertices and boxes of all items
    computed at once, and one gather for the likelihood (:meth:`PixelLikelihood.gains
    <keypose_flow.refine.likelihood.PixelLikelihood.gains>`). One ``cv2.fillPoly`` per depth rank for
    all items is not faster (OpenCV's fill costs about 1 µs per small polygon either way) and
    rasterises edges differently (8 % of the body pixels of a stride-2 window), see
    benchmarks/objective.py.

    Parameters
    ----------
    outlines : ndarray of shape (R, P, n, 2)
        Convex part outlines, pixels (:func:`capsule_outlines`); non-finite rows are skipped.
    depth : ndarray of shape (R, P)
        Part depths, metres (<= 1e-3 skipped; drawing order far to near).
    shape : (h, w)
        Image size (boxes are clipped to it).
    ranks : bool
        Fill depth ranks (``k + 1`` for the k-th farthest part) instead of labels; the result's
        ``order`` maps them back (same pixels, same painter's order).
    gap : int
        Empty rows after every block (see :class:`PackedLabels`).

    Returns
    -------
    PackedLabels
    """
    outlines = np.asarray(outlines, float)
    depth = np.asarray(depth, float)
    if outlines.ndim != 4 or depth.shape != outlines.shape[:2]:
        raise ValueError(f"render_labels_packed: need outlines (R, P, n, 2) and depth (R, P), got "
                         f"{outlines.shape} and {depth.shape}")
    h, w = shape
    R, P = depth.shape
    fin = np.isfinite(outlines)
    all_fin = bool(fin.all())
    ok = (fin.all(axis=(2, 3)) if not all_fin else np.ones((R, P), bool)) & (depth > 1e-3)     # (R, P)
    if all_fin and ok.all():            # the common case: contiguous coordinates, reduced along rows
        xs = np.ascontiguousarray(outlines[..., 0]).reshape(R, -1)
        ys = np.ascontiguousarray(outlines[..., 1]).reshape(R, -1)
        lo = np.floor(np.stack([xs.min(axis=1), ys.min(axis=1)], axis=-1))   # (R, 2)
        hi = np.ceil(np.stack([xs.max(axis=1), ys.max(axis=1)], axis=-1)) + 2
    else:
        okp = ok[..., None, None]
        lo = np.floor(np.where(okp, outlines, np.inf).min(axis=(1, 2)))      # (R, 2)
        hi = np.ceil(np.where(okp, outlines, -np.inf).max(axis=(1, 2))) + 2
    any_ok = ok.any(axis=1)
    lo[~any_ok] = 0.0
    hi[~any_ok] = 0.0
    u0 = np.clip(lo[:, 0], 0, w).astype(np.int64)
    v0 = np.clip(lo[:, 1], 0, h).astype(np.int64)
    u1 = np.clip(hi[:, 0], 0, w).astype(np.int64)
    v1 = np.clip(hi[:, 1], 0, h).astype(np.int64)
    empty = (u1 <= u0) | (v1 <= v0)
    bh = np.where(empty, 0, v1 - v0)
    bw = np.where(empty, 0, u1 - u0)
    bhg = np.where(empty, 0, bh + int(gap))
    ends = np.cumsum(bhg)
    row0 = ends - bhg
    Hc, Wc = int(ends[-1]) if R else 0, int(max(bw.max(initial=0), 1))
    canvas = np.zeros((Hc, Wc), np.uint8)
    item_of_row = np.repeat(np.arange(R), bhg)
    v_of_row = np.arange(Hc) - row0[item_of_row] + v0[item_of_row]
    u0_of_row = u0[item_of_row]
    box = np.stack([u0, v0, u1, v1], axis=-1)
    order = np.argsort(-depth, axis=1)                                        # far to near
    # every part's fixed-point outline in its item's block, in drawing order (far to near per item)
    rows = np.arange(R)[:, None]
    ranked = outlines[rows, order]                                          # (R, P, n, 2), a fresh array
    if not all_fin:
        ranked = np.where(np.isfinite(ranked), ranked, 0.0)
    ranked -= np.stack([u0, v0], axis=-1).astype(float)[:, None, None, :]     # (in place: a fresh array)
    ranked *= _SCALE
    np.rint(ranked, out=ranked)
    np.clip(ranked, -(1 << 26), 1 << 26, out=ranked)
    fixed = ranked.astype(np.int32)
    draw = ok[rows, order] & ~empty[:, None]                               # (R, P), drawing order
    # an item whose box the image border does not cut holds its parts' outlines whole: those are drawn
    # straight into the canvas, moved down to the block's rows by a whole number of pixels (in the integer
    # fixed-point vertices: the same pixels as in the block's own buffer); an item cut by the border through
    # a view of its block, which clips exactly as its own buffer
    whole = ~empty & (lo[:, 0] >= 0) & (lo[:, 1] >= 0) & (hi[:, 0] <= w) & (hi[:, 1] <= h)
    if whole.any():
        fixed[whole, :, :, 1] += (row0[whole] * _SCALE).astype(np.int32)[:, None, None]
    item, k = np.nonzero(draw)                                              # item by item, far to near
    values = (k + 1) if ranks else (order[item, k] + 1)
    # the fills run in C (map) in the painter's order, one cv2.fillConvexPoly per visible part
    if bool(whole[item].all()):
        targets = repeat(canvas)
    else:
        views = [canvas if wh else canvas[a:a + b, :c]
                 for wh, a, b, c in zip(whole.tolist(), row0.tolist(), bh.tolist(), bw.tolist())]
        targets = [views[i] for i in item.tolist()]
    deque(map(cv2.fillConvexPoly, targets, list(fixed[item, k]), values.tolist(), repeat(cv2.LINE_8),
              repeat(_SHIFT)), maxlen=0)
    return PackedLabels(canvas, box, row0, item_of_row, v_of_row, u0_of_row, order if ranks else None)


def project_parts_population(segments: np.ndarray, radii: np.ndarray, KR: np.ndarray, Kt: np.ndarray,
                             focal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`project_parts_many` for N pose sets of the same T frames (a population).

    Parameters
    ----------
    segments : ndarray of shape (N, T, P, 2, 3)
        World end points of every member's frames, metres.
    radii : ndarray of shape (P, 2)
    KR, Kt, focal : ndarray of shape (T, 3, 3), (T, 3), (T,)
        The frames' cameras (shared by the members).

    Returns
    -------
    uv (N, T, P, 2, 2), r_px (N, T, P, 2), depth (N, T, P)
        As :func:`project_parts_many`, per member.
    """
    N, T, P = segments.shape[:3]
    X = segments.reshape(N, T, P * 2, 3)
    hom = np.einsum("tij,ntkj->ntki", KR, X) + Kt[None, :, None, :]
    z = hom[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = hom[..., :2] / np.where(z > 1e-6, z, np.nan)[..., None]
        r_px = (focal[None, :, None, None] * np.asarray(radii, float)[None, None]
                / np.maximum(z, 1e-6).reshape(N, T, P, 2))
    return uv.reshape(N, T, P, 2, 2), r_px, z.reshape(N, T, P, 2).mean(axis=-1)
