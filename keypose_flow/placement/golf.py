"""Golf: the golfer's size from the linked key postures' template heights, at the depth the camera gives.

Golf's template bank is sized by the scene's camera (:mod:`keypose_flow.detect.bank_camera`): a template
of window height ``h`` pixels is the standard body rendered at ``h / nominal_height`` pixels per metre,
and at the golfer's ground point a standard body (stature 1) fills ``f · nominal_height / Z`` pixels,
``Z`` the camera depth of the body's mid-height point. The bank spans statures 0.88–1.15 in steps of
``scale_step`` (5 %), so the template that matched a key posture says how tall the golfer is:

    s_k = h_k · Z_k / (f · nominal_height)

for each retained key k (address, top, finish: the golfer stands on the same spot, three independent
matches). The clip's scale is their median (in log), drawn towards the standard body by
``weight`` (``s = exp(weight · median log s_k)``, 1: the measurement alone) and clipped to
``[min_scale, max_scale]``. It is a size, not a place: the poses keep their ground points and are
scaled about them (:func:`keypose_flow.refine.poses.scale_about_ground`), so the feet stay on z = 0.

Without a metric camera (a clip whose camera is estimated from the person's box at an assumed stature)
this returns about that assumption: the ratio is the bank's own.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detect.bank_camera import camera_from_homography

__all__ = ["GolfSize", "key_statures", "golf_body_scale"]


@dataclass(frozen=True)
class GolfSize:
    """What :func:`golf_body_scale` found.

    Attributes
    ----------
    body_scale : float
        The golfer's size / the standard body's (1.0 when not measured).
    statures : ndarray of shape (n,)
        Per retained key posture, the same ratio measured alone (NaN: not measured).
    success : bool
        At least one key measured.
    message : str
    """

    body_scale: float
    statures: np.ndarray
    success: bool
    message: str


def key_statures(K: np.ndarray, H_ground: np.ndarray, ground_xy: np.ndarray, height_px: np.ndarray,
                 nominal_height: float = 1.75) -> np.ndarray:
    """Stature (units of the standard body) that each matched template implies at its ground point.

    Parameters
    ----------
    K : ndarray of shape (3, 3)
        Intrinsics, scene pixels.
    H_ground : ndarray of shape (n, 3, 3) or (3, 3)
        Ground (X, Y, 1) -> scene pixels of each key's frame (one for a static camera).
    ground_xy : ndarray of shape (n, 2)
        The keys' ground points, metres (the track's ``ground_xy``).
    height_px : ndarray of shape (n,)
        The matched templates' window heights, scene pixels (the hypotheses' ``height_px``).
    nominal_height : float
        Metres a template's window height stands for (the bank's ``nominal_height``).

    Returns
    -------
    ndarray of shape (n,)
        ``h · Z / (f · nominal_height)``; NaN where the ground point is behind the camera or the input
        is not finite.
    """
    K = np.asarray(K, float)
    g = np.atleast_2d(np.asarray(ground_xy, float))
    h = np.asarray(height_px, float).reshape(-1)
    Hs = np.asarray(H_ground, float)
    if Hs.ndim == 2:
        Hs = np.broadcast_to(Hs, (len(g), 3, 3))
    if len(g) != len(h) or len(Hs) != len(g):
        raise ValueError(f"key_statures: ground_xy {g.shape}, height_px {h.shape} and H_ground {Hs.shape} "
                         "must have one row per key")
    f = 0.5 * (K[0, 0] + K[1, 1])
    out = np.full(len(g), np.nan)
    for i in range(len(g)):
        if not (np.isfinite(g[i]).all() and np.isfinite(h[i]) and np.isfinite(Hs[i]).all()):
            continue
        R, t = camera_from_homography(K, Hs[i])
        z = float((R @ np.array([g[i, 0], g[i, 1], 0.5 * nominal_height]) + t)[2])
        if z > 1e-6:
            out[i] = h[i] * z / (f * nominal_height)
    return out


def golf_body_scale(statures: np.ndarray, weight: float = 1.0, min_scale: float = 0.85,
                    max_scale: float = 1.2) -> GolfSize:
    """The clip's body scale from the keys' statures.

    Parameters
    ----------
    statures : ndarray of shape (n,)
        :func:`key_statures` (NaN: not measured).
    weight : float
        Fraction of the measured log-scale kept (0: the standard body, 1: the measurement).
    min_scale, max_scale : float
        Bounds of the result.

    Returns
    -------
    GolfSize
    """
    s = np.asarray(statures, float).reshape(-1)
    ok = np.isfinite(s) & (s > 0)
    if not ok.any():
        return GolfSize(1.0, s, False, "golf size: no key posture measured; the standard body's size kept")
    med = float(np.exp(np.median(np.log(s[ok]))))
    scale = float(np.clip(np.exp(weight * np.log(med)), min_scale, max_scale))
    return GolfSize(scale, s, True, f"golf size {scale:.3f} of the standard body (keys "
                    f"{', '.join(f'{x:.3f}' for x in s)}; median {med:.3f}, weight {weight:g})")
