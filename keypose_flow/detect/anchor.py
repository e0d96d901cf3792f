"""The ground anchor of a detection at the person's own scale: a continuous refinement of the template's
scale and position.

The bank's templates come in scales 10 % apart (and only up to the largest one), so the template that
wins is rarely the person's size. The chamfer match of a template smaller than the person aligns the
body's middle, where most contour points lie, and leaves the ground anchor — the template's feet —
above her feet: measured on the stress world (2026-12-18b, 445 hypotheses), −4 % of her image height
for a silhouette 8–15 % smaller than the person, +5 % for one 6–20 % larger; a pixel of a 70 px person
is 5–10 cm of depth. The retained detections of today's tracks are mostly of templates smaller than
the person (docs/notes/2026-12-18c-depth.md).

So each final hypothesis is refined: its template's contour points scaled by ``r`` about the anchor
(``round(r · dx)``, ``round(r · dy)``), the distance ``d(x, y, r) = Σ_k w_k D_k(y + r dy_k, x + r dx_k)``
on the frame's own oriented distance images (slots t−1, t, t+1, ``tau`` outside the frame), minimised
over the anchor and ``log r`` by a compass search (27 neighbours, halving steps: 4 → 1 px, 10 % → 1.25 %
in scale), then the anchor's sub-pixel position from a parabola through the distances one pixel either
side. The scale is bounded to ``[r_min, r_max]`` of the template's. The objective is the same
scale-normalised distance the detector ranks by, ``d · r^(−γ)`` (γ = ``scale_exponent``), so a larger
template is not penalised for the larger distances of its spread-out points.

Which hypotheses are kept, and their scores, do not change: only where each stands (``u``, ``v``) and
how tall it is (``height_px`` times ``r``).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["refine_anchors"]

#: log-scale step of the grid of scales searched (a quarter of the bank's 10 %)
_GRID_STEP = np.log(1.1) / 4
_MAX_MOVES = 24


def _gather(D: np.ndarray, ch: np.ndarray, yy: np.ndarray, xx: np.ndarray, tau: float) -> np.ndarray:
    """``D[ch, yy, xx]`` with ``tau`` outside the image; ``yy``, ``xx`` int arrays of any shape."""
    _, H, W = D.shape
    inside = (yy >= 0) & (yy < H) & (xx >= 0) & (xx < W)
    out = D[ch, np.clip(yy, 0, H - 1), np.clip(xx, 0, W - 1)]
    return np.where(inside, out, np.float32(tau))


def _cost(D, dx, dy, ch, w, x, y, l, gamma, tau):
    """Scale-normalised distance of one template at anchors ``x, y`` (M,) int and log scales ``l`` (M,)."""
    r = np.exp(l)[:, None]
    xx = x[:, None] + np.rint(r * dx[None]).astype(np.int64)
    yy = y[:, None] + np.rint(r * dy[None]).astype(np.int64)
    d = _gather(D, np.broadcast_to(ch, xx.shape), yy, xx, tau) @ w
    return d * np.exp(-gamma * l)


def refine_one(D: np.ndarray, dx: np.ndarray, dy: np.ndarray, ch: np.ndarray, w: np.ndarray, x: int, y: int,
               tau: float, gamma: float = 0.5, r_min: float = 0.8, r_max: float = 1.5,
               coarse: np.ndarray | None = None) -> tuple[float, float, float, float]:
    """Refine one match (module docstring).

    Parameters
    ----------
    D : ndarray of shape (3 · n_bins, H, W), float32
        The oriented truncated distance images of frames t−1, t, t+1 stacked slot by slot (channel
        ``slot · n_bins + bin``), pixels.
    dx, dy, ch : ndarray of shape (P,), int
        The template's points: offsets from the anchor (pixels) and channels.
    w : ndarray of shape (P,), float
        Their weights (sum 1).
    x, y : int
        The match's anchor, pixels of ``D``.
    tau : float
        Distance truncation (the value outside the image), pixels.
    gamma : float
        Scale normalisation exponent.
    r_min, r_max : float
        Bounds of the scale relative to the template's.
    coarse : ndarray of shape (P,) bool, optional
        The points the scale grid is searched with (the bank's coarse points; default all); the final
        search uses all.

    Returns
    -------
    x, y : float
        Refined anchor, pixels (sub-pixel).
    r : float
        Scale relative to the template's.
    cost : float
        ``d · r^(−γ)`` at the refined integer anchor, pixels.
    """
    dx, dy = np.asarray(dx, np.float64), np.asarray(dy, np.float64)
    ch, w = np.asarray(ch, np.int64), np.asarray(w, np.float64)
    # scaled about the points' weighted centre: a template of the wrong size aligns the body's middle,
    # so about it the scale barely moves the match and the search can change one at a time
    # (a whole pixel, so that at r = 1 every point lands on its own pixel)
    mx, my = float(np.rint(w @ dx)), float(np.rint(w @ dy))
    ex, ey = dx - mx, dy - my
    lo, hi = np.log(r_min), np.log(r_max)
    # every scale of a grid (steps of 2.4 %) at once, each with its own centre, moved by compass steps
    L = np.arange(np.ceil(lo / _GRID_STEP), np.floor(hi / _GRID_STEP) + 1) * _GRID_STEP
    L = np.union1d(L, [0.0])
    n = len(L)
    px = np.full(n, int(round(x + mx)))
    py = np.full(n, int(round(y + my)))
    k = np.ones(len(w), bool) if coarse is None or not np.any(coarse) else np.asarray(coarse, bool)
    gx, gy, gc, gw = ex[k], ey[k], ch[k], w[k] / w[k].sum()
    cur = _cost(D, gx, gy, gc, gw, px, py, L, gamma, tau)
    o = np.array([-1, 0, 1])
    ox, oy = (a.ravel() for a in np.meshgrid(o, o, indexing="ij"))
    for step in (2, 1):
        for _ in range(_MAX_MOVES):
            nx = (px[:, None] + step * ox[None]).ravel()
            ny = (py[:, None] + step * oy[None]).ravel()
            c = _cost(D, gx, gy, gc, gw, nx, ny, np.repeat(L, 9), gamma, tau).reshape(n, 9)
            j = np.argmin(c, axis=1)
            better = c[np.arange(n), j] < cur - 1e-9
            if not better.any():
                break
            px = np.where(better, nx.reshape(n, 9)[np.arange(n), j], px)
            py = np.where(better, ny.reshape(n, 9)[np.arange(n), j], py)
            cur = np.where(better, c[np.arange(n), j], cur)
    k = int(np.argmin(cur))
    cx, cy, cl = int(px[k]), int(py[k]), float(L[k])
    best = float(_cost(D, ex, ey, ch, w, np.array([cx]), np.array([cy]), np.array([cl]), gamma, tau)[0])
    # then a finer compass search in scale and position together
    ox, oy, ol = (a.ravel() for a in np.meshgrid(o, o, o, indexing="ij"))
    for sl in (_GRID_STEP / 2, _GRID_STEP / 4):
        for _ in range(_MAX_MOVES):
            nx, ny = cx + ox, cy + oy
            nl = np.clip(cl + sl * ol, lo, hi)
            c = _cost(D, ex, ey, ch, w, nx, ny, nl, gamma, tau)
            i = int(np.argmin(c))
            if not c[i] < best - 1e-9:
                break
            best, cx, cy, cl = float(c[i]), int(nx[i]), int(ny[i]), float(nl[i])
    # sub-pixel: a parabola through the costs one pixel either side, per axis
    side = _cost(D, ex, ey, ch, w, np.array([cx - 1, cx + 1, cx, cx]), np.array([cy, cy, cy - 1, cy + 1]),
                 np.full(4, cl), gamma, tau)
    offs = []
    for a, b in ((side[0], side[1]), (side[2], side[3])):
        curv = a + b - 2.0 * best
        offs.append(float(np.clip(0.5 * (a - b) / curv, -0.5, 0.5)) if curv > 1e-9 else 0.0)
    r = float(np.exp(cl))
    return cx + offs[0] - r * mx, cy + offs[1] - r * my, r, best


def refine_anchors(distances: Callable[[int], np.ndarray], n_frames: int, points, frame: np.ndarray,
                   template: np.ndarray, x: np.ndarray, y: np.ndarray, tau: float, gamma: float = 0.5,
                   r_min: float = 0.8, r_max: float = 1.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`refine_one` for every hypothesis of a video.

    Parameters
    ----------
    distances : callable
        ``distances(t)`` → the (n_bins, H, W) distance images of frame t (called once per needed frame,
        in increasing order).
    n_frames : int
    points : keypose_flow.detect.chamfer.PointSet
        The bank's points (``template`` indexes its templates).
    frame, template : ndarray of shape (N,), int
    x, y : ndarray of shape (N,), float
        The matches' anchors, pixels of the distance images.
    tau, gamma, r_min, r_max : float
        As :func:`refine_one`.

    Returns
    -------
    x, y : ndarray of shape (N,), float
        Refined anchors.
    r : ndarray of shape (N,), float
        Scale of each match relative to its template's.
    """
    frame = np.asarray(frame, np.int64)
    x_out = np.asarray(x, float).copy()
    y_out = np.asarray(y, float).copy()
    r_out = np.ones(len(frame))
    cache: dict[int, np.ndarray] = {}
    for t in np.unique(frame):
        need = [min(max(int(i), 0), n_frames - 1) for i in (t - 1, t, t + 1)]
        for j in need:
            if j not in cache:
                cache[j] = distances(j)
        for old in [k for k in cache if k < need[0]]:
            del cache[old]
        D = np.concatenate([cache[j] for j in need])
        for i in np.flatnonzero(frame == t):
            a, b = points.start[template[i]], points.start[template[i] + 1]
            x_out[i], y_out[i], r_out[i], _ = refine_one(
                D, points.dx[a:b], points.dy[a:b], points.channel[a:b], points.weight[a:b],
                int(round(x[i])), int(round(y[i])), tau, gamma, r_min, r_max)
    return x_out, y_out, r_out
