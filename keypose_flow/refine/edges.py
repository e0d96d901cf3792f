"""The edge term: oriented chamfer of the rendered body's *visible* contours against the image's edges.

Silhouettes and per-part colour cannot tell which leg is in front when both legs wear the same
clothes: the mirrored walk (the same walk half a cycle shifted) covers nearly the same pixels with the
same colours. What differs is self-occlusion — the near leg and arm hide the far ones, and their
outlines cross the body. This term scores exactly those outlines.

**Rendered contours.** The body is rendered by depth (the painter's order of
:mod:`keypose_flow.render.parts`: every pixel shows its nearest part) into a canvas of *depth ranks*
(larger = nearer). A body pixel is a contour pixel when one of its 4 neighbours shows a farther part or
the background: the silhouette's outline plus the internal *occluding* contours (a near limb's outline
where it crosses the torso or the other leg), always on the side of the part in front. A part's outline
that is hidden behind a nearer part is not in the map, so it does not count. Two labels also meet where
connected parts join (knee, hip, shoulder, ...); those seams are no edges in the image, so a contour
pixel between two connected parts within ``seam_radius`` times the joining end's radius of the joint
(:func:`body_seams`) is left out. Contours on the image's outermost rows and columns are left out too
(the body is cut there, not outlined). Each contour pixel's orientation is its front part's outward
normal (from the part's projected axis to the pixel).

**Image edges.** Canny on the grey frame (after a 3 x 3 Gaussian blur) at full resolution, each edge
pixel binned by its gradient direction modulo 180° into ``edge_bins`` bins; with a background model
only the edges on or within ``foreground_margin`` pixels of a pixel that differs from the background
(by more than ``foreground_threshold`` levels in a channel) are kept: the person's outline and the edges
inside her, without the clutter of a textured background away from her. For every bin, ``cv2.distanceTransform`` gives the
distance to the nearest edge pixel of that bin or its two neighbours (orientation tolerance ±1.5 bins),
once per frame; the table keeps ``min(d, τ) / τ`` (``τ = edge_truncation`` full-resolution pixels) at the
likelihood's kept pixels.

**The term.** Frame t's edge cost ``c_t`` is the mean of the table over its contour pixels (in
[0, 1]; 1 for a frame without a visible contour), and the objective adds ``edge_weight * sum_t c_t``
(nats per frame, like the likelihood's ``-G_t / N``). See docs/refine.md for the measurements.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

from ..params import param
from .likelihood import FrameTables

__all__ = ["EdgeSettings", "EdgeMaps", "body_seams", "edge_costs", "image_edges"]

#: cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)), written out (no OpenCV at import: issue 18)
_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)

#: the per-frame distance tables of :class:`EdgeMaps`, kept by the frame's content (the chain choice scores
#: every candidate on the same frames); ~0.6 MB per 320 x 240 frame at stride 2
EDGE_TABLES = FrameTables(96 << 20)


@dataclass
class EdgeSettings:
    """The edge term's settings (the refiner stages' and :func:`~.evidence.image_evidence`'s parameters)."""

    edge_weight: float = param(0.0, "weight of the edge term: nats per frame whose visible contours all "
                                    "lie edge_truncation or more from an image edge of their orientation "
                                    "(0: off)", low=0.0, high=100.0)
    edge_truncation: float = param(6.0, "edge term: chamfer distances are truncated at this many "
                                        "full-resolution pixels", low=0.5, high=100.0)
    edge_bins: int = param(8, "edge term: orientation bins over 180 degrees", low=2, high=36)
    canny_low: float = param(20.0, "edge term: Canny's lower hysteresis threshold, grey levels",
                             low=0.0, high=1000.0)
    canny_high: float = param(60.0, "edge term: Canny's upper hysteresis threshold, grey levels",
                              low=0.0, high=1000.0)
    edge_background: bool = param(True, "edge term: keep only the frame's edges on or next to pixels that "
                                        "differ from the background model (needs a background)")
    foreground_threshold: float = param(30.0, "edge term: a pixel differs from the background when a colour "
                                              "channel differs by more than this, levels", low=0.0, high=255.0)
    foreground_margin: int = param(3, "edge term: edges this many pixels from a differing pixel are kept",
                                   low=0, high=50)
    seam_radius: float = param(2.0, "edge term: contours between two connected parts within this many "
                                    "radii of their joint are seams, not edges", low=0.0, high=10.0)


def image_edges(frame: np.ndarray, n_bins: int, low: float, high: float,
                background: np.ndarray | None = None, threshold: float = 30.0, margin: int = 3) -> np.ndarray:
    """Edge pixels of one frame binned by orientation.

    Parameters
    ----------
    frame : ndarray of shape (H, W, 3) uint8 BGR
    n_bins : int
        Orientation bins over [0, 180°) of the grey-level gradient's direction.
    low, high : float
        Canny's hysteresis thresholds, grey levels.
    background : ndarray of shape (H, W, 3) uint8, optional
        The background model's image of the frame: only edges within ``margin`` pixels of a pixel
        whose colour differs from it by more than ``threshold`` levels in some channel are kept (the
        person's outline and the edges inside it; the background's clutter away from her goes).
    threshold : float
        Levels.
    margin : int
        Pixels.

    Returns
    -------
    ndarray of shape (H, W) int8
        Bin of every edge pixel, -1 elsewhere.
    """
    grey = cv2.GaussianBlur(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), (3, 3), 0)
    edges = cv2.Canny(grey, low, high, L2gradient=True) > 0
    if background is not None:
        fg = (cv2.absdiff(frame, background).max(axis=-1) > threshold).astype(np.uint8)
        if margin > 0:
            fg = cv2.dilate(fg, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))
        edges &= fg > 0
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    ang = np.mod(np.arctan2(gy, gx), np.pi)
    b = np.minimum((ang * (n_bins / np.pi)).astype(np.int16), n_bins - 1)
    return np.where(edges, b, -1).astype(np.int8)


class EdgeMaps:
    """Truncated oriented distance tables of a window's frames (computed once per frame).

    Parameters
    ----------
    frames : ndarray of shape (n, H, W, 3) uint8 BGR
    stride : int
        The likelihood's kept-pixel stride: the tables are sampled at ``frames[:, ::stride, ::stride]``.
    settings : EdgeSettings
    backgrounds : ndarray of shape (n, H, W, 3) uint8, optional
        Used when ``settings.edge_background``.

    Attributes
    ----------
    cost : ndarray of shape (n, edge_bins, h, w) float32
        ``min(d, τ) / τ``: d the distance (full-resolution pixels) from a kept pixel to the nearest
        image edge of the bin or its two neighbours.
    n_bins : int
    """

    def __init__(self, frames: np.ndarray, stride: int, settings: EdgeSettings,
                 backgrounds: np.ndarray | None = None):
        frames = np.asarray(frames)
        if frames.ndim != 4:
            raise ValueError(f"EdgeMaps: frames must be (n, H, W, 3) uint8 BGR, got {frames.shape}")
        nb, s = int(settings.edge_bins), int(stride)
        tau = float(settings.edge_truncation)
        if nb < 2 or s < 1 or not tau > 0:
            raise ValueError(f"EdgeMaps: need edge_bins >= 2, stride >= 1, edge_truncation > 0; got {nb}, "
                             f"{s}, {tau}")
        use_bg = backgrounds is not None and bool(settings.edge_background)
        n, H, W = frames.shape[:3]
        h, w = -(-H // s), -(-W // s)
        self.n_bins = nb
        self.stride = s
        self.truncation = tau
        self.cost = np.empty((n, nb, h, w), np.float32)
        conf = (use_bg, nb, s, tau, float(settings.canny_low), float(settings.canny_high),
                float(settings.foreground_threshold), int(settings.foreground_margin))
        for t in range(n):                 # a frame's tables are kept by content (EDGE_TABLES): same values
            key = EDGE_TABLES.key(frames[t], backgrounds[t] if use_bg else None, conf)
            kept = EDGE_TABLES.get(key)
            if kept is not None:
                self.cost[t] = kept[0]
                continue
            bins = image_edges(frames[t], nb, settings.canny_low, settings.canny_high,
                               backgrounds[t] if use_bg else None, settings.foreground_threshold,
                               settings.foreground_margin)
            for b in range(nb):
                near = (bins == b) | (bins == (b + 1) % nb) | (bins == (b - 1) % nb)
                if not near.any():
                    self.cost[t, b] = 1.0
                    continue
                d = cv2.distanceTransform(np.where(near, 0, 255).astype(np.uint8), cv2.DIST_L2, 3)
                self.cost[t, b] = np.minimum(d[::s, ::s], tau) / tau
            EDGE_TABLES.put(key, self.cost[t].copy())
        self.shape = (h, w)

    @property
    def n_frames(self) -> int:
        return self.cost.shape[0]


def body_seams(body, rest_joints: np.ndarray, seam_radius: float = 2.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joints where two connected parts meet (their label boundary there is no image edge).

    Two parts are connected when, in the rest pose, an end of one lies within the sum of the two end
    radii of an end of the other; the seam is the later part's joining end.

    Parameters
    ----------
    body : BodyModel
        P parts (``weights (P, 2, B)``, ``radii (P, 2)`` metres).
    rest_joints : ndarray of shape (B, 3)
        A rest pose of the skeleton (``Skeleton.rest_joints()``), metres.
    seam_radius : float
        Radius of a seam in units of its end's radius.

    Returns
    -------
    pairs : ndarray of shape (S, 2) int
        The two parts ``(p, q)``, p < q.
    weights : ndarray of shape (S, B)
        The seam point as a combination of the joints (``weights @ joints``).
    radius : ndarray of shape (S,)
        Metres.
    """
    W = np.asarray(body.weights, float)
    seg = np.einsum("peb,bk->pek", W, np.asarray(rest_joints, float))
    r = np.asarray(body.radii, float)
    pairs, weights, radius = [], [], []
    P = len(r)
    for p in range(P):
        for q in range(p + 1, P):
            d = np.linalg.norm(seg[p][:, None] - seg[q][None], axis=-1)
            ep, eq = np.unravel_index(np.argmin(d), d.shape)
            if d[ep, eq] < r[p, ep] + r[q, eq]:
                pairs.append((p, q))
                weights.append(W[q, eq])
                radius.append(seam_radius * r[q, eq])
    B = W.shape[-1]
    return (np.asarray(pairs, int).reshape(-1, 2), np.asarray(weights, float).reshape(-1, B),
            np.asarray(radius, float))


def pair_table(pairs: np.ndarray, n_parts: int) -> np.ndarray:
    """(P + 1, P + 1) int: seam index of a pair of parts (either order), -1 where none; row/column P
    is the background."""
    tab = np.full((n_parts + 1, n_parts + 1), -1, np.intp)
    for s, (p, q) in enumerate(np.asarray(pairs, int)):
        tab[p, q] = tab[q, p] = s
    return tab


def edge_costs(packed, frame: np.ndarray, maps: EdgeMaps, axes: np.ndarray,
               seams_uv: np.ndarray | None = None, seams_r: np.ndarray | None = None,
               pairs: np.ndarray | None = None, shape: tuple[int, int] | None = None,
               nz: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean oriented chamfer cost of every item's visible contours.

    Parameters
    ----------
    packed : PackedLabels
        Depth-rank canvas (``render_labels_packed(..., ranks=True, gap=1)``) of R items on the kept grid.
    frame : ndarray of shape (R,) int
        Frame of ``maps`` each item shows.
    maps : EdgeMaps
    axes : ndarray of shape (R, P, 2, 2)
        Projected part end points on the kept grid, pixels (the contour normals).
    seams_uv : ndarray of shape (R, S, 2), optional
        Projected seam points (:func:`body_seams`), kept-grid pixels; None: no seam is left out.
    seams_r : ndarray of shape (R, S)
        Seam radii, kept-grid pixels.
    pairs : ndarray of shape (P + 1, P + 1) int
        :func:`pair_table` of the seams.
    shape : (h, w)
        The kept grid (default ``maps.shape``).
    nz : ndarray of int, optional
        ``packed.body_nonzero()`` (flat canvas indices of the body pixels, ascending) if the caller has
        it: contour pixels are body pixels, so only those are compared (the same pixels in the same order
        as a scan of the whole canvas).

    Returns
    -------
    cost : ndarray of shape (R,) float64
        Mean of ``maps.cost`` over the item's contour pixels, in [0, 1]; 1 where it has none.
    count : ndarray of shape (R,) int64
        Contour pixels per item.
    """
    if packed.order is None:
        raise ValueError("edge_costs: the canvas must hold depth ranks; render it with "
                         "render_labels_packed(..., ranks=True, gap=1)")
    R = packed.n_items
    h, w = maps.shape if shape is None else shape
    canvas = packed.canvas
    Wc = canvas.shape[1]
    if R == 0 or canvas.size == 0:
        return np.ones(R), np.zeros(R, np.int64)
    # outside the canvas is background (as beyond every block's box), so every item sees the same rule
    low = cv2.erode(canvas, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    if nz is None:
        k = np.flatnonzero(cv2.compare(low, canvas, cv2.CMP_LT))        # front side of a depth edge
        front = canvas.ravel()[k].astype(np.intp)
        back = low.ravel()[k].astype(np.intp)
    else:                                                               # the same, among the body pixels
        cv, lv = canvas.ravel()[nz], low.ravel()[nz]
        on = lv < cv
        k = nz[on]
        front = cv[on].astype(np.intp)
        back = lv[on].astype(np.intp)
    if k.size == 0:
        return np.ones(R), np.zeros(R, np.int64)
    row = k // Wc
    item = packed.item_of_row[row]
    u = packed.u0_of_row[row] + (k - row * Wc)
    v = packed.v_of_row[row]
    keep = (u > 0) & (u < w - 1) & (v > 0) & (v < h - 1)
    order = packed.order
    P = order.shape[1]
    oflat = order.ravel()
    f = oflat[item * P + front - 1]
    if seams_uv is not None and seams_uv.shape[1]:
        g = np.where(back > 0, oflat[item * P + np.maximum(back, 1) - 1], P)
        sid = pairs[f, g]
        on = np.flatnonzero(sid >= 0)
        if on.size:
            si, it = sid[on], item[on]
            du = u[on] - seams_uv[it, si, 0]
            dv = v[on] - seams_uv[it, si, 1]
            keep[on[du * du + dv * dv < seams_r[it, si] ** 2]] = False
    sel = np.flatnonzero(keep)
    item, u, v, f, row = item[sel], u[sel], v[sel], f[sel], row[sel]
    # every part's projected axis (x0, y0) + s (dx, dy), per item and part, gathered per contour pixel
    ax = axes.reshape(-1, 4)                                            # (R P, 4): x0, y0, x1, y1
    x0a, y0a = ax[:, 0], ax[:, 1]
    dxa, dya = ax[:, 2] - x0a, ax[:, 3] - y0a
    dena = np.maximum(dxa * dxa + dya * dya, 1e-12)
    ip = item * P + f
    x0, y0, dx, dy = x0a[ip], y0a[ip], dxa[ip], dya[ip]
    px, py = u - x0, v - y0
    tt = np.clip((px * dx + py * dy) / dena[ip], 0.0, 1.0)
    nb = maps.n_bins
    ang = np.arctan2(py - tt * dy, px - tt * dx)                       # outward normal, (-pi, pi]
    b = np.floor(ang * (nb / np.pi)).astype(np.intp) % nb                # mod 180 degrees
    # the table's flat index: frame, bin, image row, column (the row's part of it per canvas row)
    base = (np.asarray(frame, np.intp)[packed.item_of_row] * nb * h + packed.v_of_row) * w
    c = maps.cost.ravel()[base[row] + b * (h * w) + u]
    count = np.bincount(item, minlength=R)
    total = np.bincount(item, weights=c, minlength=R)
    return np.where(count > 0, total / np.maximum(count, 1), 1.0), count
