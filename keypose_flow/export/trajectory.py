"""Ground-plane trajectory with headings and instantaneous speed (the paper's Fig. 18), via matplotlib's Agg
canvas (a bare ``Figure``: no pyplot, no global backend change)."""
from __future__ import annotations

import io

import numpy as np

__all__ = ["instantaneous_speed", "trajectory_figure"]


def instantaneous_speed(xy: np.ndarray, fps: float, window_s: float = 0.4) -> np.ndarray:
    """Speed of a ground path, smoothed over ``window_s`` seconds.

    Parameters
    ----------
    xy : ndarray of shape (T, 2)
        Ground positions, metres (NaN where unknown).
    fps : float
        Frames per second.
    window_s : float
        Width of the moving average applied to the velocity, seconds (the root sways within a step).

    Returns
    -------
    ndarray of shape (T,)
        Metres per second (NaN where the position is unknown).
    """
    xy = np.asarray(xy, float)
    T = len(xy)
    if T < 2:
        return np.full(T, np.nan)
    v = np.gradient(xy, axis=0) * fps
    ok = np.isfinite(v).all(axis=1)
    n = max(1, int(round(window_s * fps)))
    if n > 1:
        k = np.ones(n)
        vz = np.where(ok[:, None], v, 0.0)
        num = np.stack([np.convolve(vz[:, d], k, mode="same") for d in range(2)], axis=1)
        den = np.convolve(ok.astype(float), k, mode="same")
        with np.errstate(invalid="ignore", divide="ignore"):
            v = num / den[:, None]
    s = np.linalg.norm(v, axis=1)
    s[~ok] = np.nan
    return s


def trajectory_figure(root_xy: np.ndarray, heading: np.ndarray, fps: float,
                      valid: np.ndarray | None = None, gt_xy: np.ndarray | None = None,
                      gt_heading: np.ndarray | None = None, detections_xy: np.ndarray | None = None,
                      arrow_every_s: float = 0.5, title: str = "", dpi: int = 100) -> bytes:
    """Plot the recovered root on the ground, heading arrows, and the speed over time.

    Parameters
    ----------
    root_xy : ndarray of shape (T, 2)
        Recovered root ground positions, metres.
    heading : ndarray of shape (T,)
        Recovered headings, radians.
    fps : float
    valid : ndarray of shape (T,) bool, optional
    gt_xy, gt_heading : ndarray, optional
        Ground truth, drawn in grey.
    detections_xy : ndarray of shape (K, 2), optional
        Retained key-pose detections (the linker's track), drawn as black crosses.
    arrow_every_s : float
        Seconds between heading arrows.
    title : str
    dpi : int

    Returns
    -------
    bytes
        PNG of a two-panel figure: left, the ground plane (path coloured by speed, arrows for the
        heading); right, the instantaneous speed in m/s against time in seconds.
    """
    # matplotlib is imported here, not at module level (plugin discovery imports this module on every
    # run); a bare Figure renders with Agg and leaves the user's pyplot backend alone
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    xy = np.asarray(root_xy, float)[:, :2].copy()
    T = len(xy)
    valid = np.ones(T, bool) if valid is None else np.asarray(valid, bool)
    xy[~valid] = np.nan
    hd = np.asarray(heading, float)
    speed = instantaneous_speed(xy, fps)
    time = np.arange(T) / fps
    fig = Figure(figsize=(9.0, 4.0))
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.2, 1]})
    if gt_xy is not None:
        g = np.asarray(gt_xy, float)[:, :2]
        ax.plot(g[:, 0], g[:, 1], color="0.7", lw=3, label="ground truth", zorder=1)
        ax2.plot(time, instantaneous_speed(g, fps), color="0.6", lw=2, label="ground truth")
    seg = np.stack([xy[:-1], xy[1:]], axis=1)
    ok = np.isfinite(seg).all(axis=(1, 2))
    if ok.any():
        sp = 0.5 * (speed[:-1] + speed[1:])
        lc = LineCollection(seg[ok], cmap="viridis", linewidths=2, zorder=2)
        lc.set_array(np.nan_to_num(sp[ok]))
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, label="speed (m/s)", fraction=0.046, pad=0.04)
        step = max(1, int(round(arrow_every_s * fps)))
        a = np.nonzero(valid)[0][::step]
        L = 0.25
        ax.quiver(xy[a, 0], xy[a, 1], np.cos(hd[a]) * L, np.sin(hd[a]) * L, angles="xy", scale_units="xy",
                  scale=1, width=0.004, color="C3", zorder=3, label="heading")
        if gt_heading is not None and gt_xy is not None:
            g = np.asarray(gt_xy, float)[:, :2]
            gh = np.asarray(gt_heading, float)
            ax.quiver(g[a, 0], g[a, 1], np.cos(gh[a]) * L, np.sin(gh[a]) * L, angles="xy",
                      scale_units="xy", scale=1, width=0.003, color="0.5", zorder=1)
    if detections_xy is not None and len(detections_xy):
        d = np.asarray(detections_xy, float)
        ax.plot(d[:, 0], d[:, 1], "kx", ms=6, label="key-pose detections", zorder=4)
    pts = np.concatenate([xy[np.isfinite(xy).all(1)]] + ([np.asarray(gt_xy, float)[:, :2]] if gt_xy is not None else []))
    if len(pts):
        lo, hi = pts.min(0), pts.max(0)
        c, r = 0.5 * (lo + hi), 0.5 * max(hi - lo) + 0.5
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(loc="best", fontsize=7)
    ax.set_title(title or "ground-plane trajectory", fontsize=9)
    ax2.plot(time, speed, color="C0", lw=1.5, label="recovered")
    top = np.nanmax(np.concatenate([speed[np.isfinite(speed)], [1.0]]))
    ax2.set_ylim(0.0, 1.15 * top)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("speed (m/s)")
    ax2.set_title("instantaneous speed", fontsize=9)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
