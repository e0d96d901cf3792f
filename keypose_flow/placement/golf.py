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

**The depth from the golfer's size** (:func:`depth_from_stature`). The keys' ground point and their
template heights are two measurements of one (place, size) pair only through the feet's row: a golfer
placed a little nearer and drawn a little larger fits the image as well (stress train g17, 5°: the keys
42 cm too near and their statures 0.932 against the true 0.922). A stature prior (the golfer is the
standard body give or take ``stature_sigma``) makes the heights a second, independent measurement of the
distance: at stature 1 the matched heights put him at ``λ / s`` along the camera's horizontal line of
sight (λ the keys' distance, s their median stature), with σ ``stature_sigma · λ / s``, against the
feet's σ ``|dλ/dv| · σ_v``; the two combine by their variances. The keys' anchor row is itself less sure
from a low camera, which sees the feet edge-on: on the 12 stress train swings the swing's mean anchor row
is off the true root's ground pixel by RMS 2.0 px at 5–15°, 0.75 px at 15–25°, 0.33 px at 25–35°, and
``σ_v = anchor_sigma_tan / tan(elevation)`` with ``anchor_sigma_tan`` 0.25 px (their RMS of error ·
tan(elevation)) follows it. Above ~20° the feet are then a few centimetres sure and the prior moves
next to nothing; at 5–10° they are 30–50 cm unsure and the prior counts.

**Where the feet stand** (:func:`feet_row`). At a low camera a pixel of the ground anchor's row is a lot
of depth (7° elevation, 8.7 m: 20 cm), and a key's anchor comes from the chamfer match of the whole
template, whose middle (arms, club, torso) pulls it by 1–3 px. The feet are planted from the address to
the finish, so the clip's median image holds them sharp and without the sensor's noise; the address
template's lowest points alone (its feet, the ``band`` of its height above its lowest contour point)
matched at the key's column on that image's oriented distances, shifted vertically only (from the key's
row down the costs to their nearest minimum), give the row of the ground under the golfer from the
soles' edges.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detect.bank_camera import camera_from_homography

__all__ = ["GolfSize", "key_statures", "golf_body_scale", "feet_row", "SightDepth", "depth_from_stature"]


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


def feet_row(D: np.ndarray, dx: np.ndarray, dy: np.ndarray, channel: np.ndarray, x: float, y: float,
             height_px: float, band: float = 0.12, search: int = 5, tau: float = 12.0) -> tuple[float, bool]:
    """The ground anchor's image row from a template's feet alone (module docstring).

    Parameters
    ----------
    D : ndarray of shape (C, H, W), float32
        Oriented truncated distance images, channel ``slot · n_bins + bin`` as the template's points
        (the same image in every slot for a still image), pixels.
    dx, dy, channel : ndarray of shape (P,), int
        The template's contour points: offsets from its ground anchor (pixels) and channels.
    x, y : float
        The match's ground anchor (the hypothesis's ``u``, ``v``), pixels of ``D``.
    height_px : float
        The template's window height, pixels (``band`` is a fraction of it).
    band : float
        The points within this fraction of the height above the template's lowest point are its feet.
    search : int
        Vertical offsets searched, ± pixels.
    tau : float
        The distance outside the image, pixels.

    Returns
    -------
    y : float
        The anchor's row, pixels: the minimum of the feet's mean distance nearest to the match's row (a
        descent from it; the ground's texture has minima of its own farther off), sub-pixel by a parabola
        through the costs one pixel either side; the input ``y`` when not measured.
    success : bool
        False when the template has fewer than 3 feet points, or the descent ends on the search's edge
        (the feet are not within ``search`` px of the match: nothing is moved).
    """
    dx, dy, ch = (np.asarray(a, np.int64).reshape(-1) for a in (dx, dy, channel))
    if not (len(dx) == len(dy) == len(ch)):
        raise ValueError(f"feet_row: dx {dx.shape}, dy {dy.shape} and channel {ch.shape} must have one entry "
                         "per contour point")
    if D.ndim != 3 or (len(ch) and ch.max() >= D.shape[0]):
        raise ValueError(f"feet_row: D must be (channels, H, W) holding the points' channels up to "
                         f"{int(ch.max()) if len(ch) else 0}, got {D.shape}")
    if not (np.isfinite(x) and np.isfinite(y)) or len(dy) == 0:
        return float(y), False
    feet = dy >= dy.max() - band * float(height_px)
    if feet.sum() < 3:
        return float(y), False
    fx, fy, fc = dx[feet], dy[feet], ch[feet]
    _, H, W = D.shape
    xi, yi = int(round(float(x))), int(round(float(y)))
    offs = np.arange(-int(search), int(search) + 1)
    xx = xi + fx[None, :]
    yy = yi + offs[:, None] + fy[None, :]
    inside = (xx >= 0) & (xx < W) & (yy >= 0) & (yy < H)
    d = np.where(inside, D[np.broadcast_to(fc, yy.shape), np.clip(yy, 0, H - 1), np.clip(xx, 0, W - 1)], tau)
    c = d.mean(axis=1)
    # the ground texture's own edges leave other minima farther away: descend from the match's row to the
    # nearest minimum, not the lowest of the range
    j = int(search)
    while 0 < j < len(c) - 1 and min(c[j - 1], c[j + 1]) < c[j]:
        j = j - 1 if c[j - 1] < c[j + 1] else j + 1
    if j == 0 or j == len(c) - 1:
        return float(y), False
    curv = c[j - 1] + c[j + 1] - 2.0 * c[j]
    sub = float(np.clip(0.5 * (c[j - 1] - c[j + 1]) / curv, -0.5, 0.5)) if curv > 1e-9 else 0.0
    return float(yi + offs[j] + sub), True


@dataclass(frozen=True)
class SightDepth:
    """What :func:`depth_from_stature` found.

    Attributes
    ----------
    ground_xy : ndarray of shape (2,)
        The combined ground point, metres (the input's when not measured).
    shift : ndarray of shape (2,)
        ``ground_xy`` − the input's, metres (along the camera's horizontal line of sight).
    distance, distance_stature : float
        The input's and the stature's horizontal distance from the camera's foot, metres.
    sigma_feet, sigma_stature : float
        Their σ, metres.
    success : bool
    message : str
    """

    ground_xy: np.ndarray
    shift: np.ndarray
    distance: float
    distance_stature: float
    sigma_feet: float
    sigma_stature: float
    success: bool
    message: str


def depth_from_stature(K: np.ndarray, H_ground: np.ndarray, ground_xy: np.ndarray, height_px: np.ndarray,
                       anchor_sigma_tan: float, stature_sigma: float, nominal_height: float = 1.75,
                       iterations: int = 4) -> SightDepth:
    """The swing's ground point along the camera's line of sight from its feet and its size (module docstring).

    Parameters
    ----------
    K : ndarray of shape (3, 3)
        Intrinsics, scene pixels.
    H_ground : ndarray of shape (3, 3)
        Ground (X, Y, 1) -> scene pixels (a static camera).
    ground_xy : ndarray of shape (2,)
        The swing's ground point from its keys' anchors (the track's mean), metres.
    height_px : ndarray of shape (n,)
        The keys' matched template heights, scene pixels (NaN: not measured).
    anchor_sigma_tan : float
        σ of the swing's anchor row (the feet's measurement) times the tangent of the camera's elevation
        over the ground point, pixels: the row's σ is ``anchor_sigma_tan / tan(elevation)`` (the feet are
        seen edge-on from a low camera and their row is the less sure for it).
    stature_sigma : float
        σ of the golfer's stature about the standard body's, fraction (the prior); <= 0: off.
    nominal_height : float
        Metres a template's window height stands for.
    iterations : int
        Fixed-point steps of the stature's distance (the depth of the body's middle is not exactly
        proportional to the distance on the ground).

    Returns
    -------
    SightDepth
        ``success`` False (the input kept) when the prior is off, no height is measured, or the camera
        does not see the ground point in front of it.
    """
    from ..detect.bank_camera import camera_from_homography
    from ..camera import apply_homography

    g0 = np.asarray(ground_xy, float).reshape(2)
    h = np.asarray(height_px, float).reshape(-1)
    h = h[np.isfinite(h) & (h > 0)]

    def kept(msg: str) -> SightDepth:
        return SightDepth(g0.copy(), np.zeros(2), float("nan"), float("nan"), float("nan"), float("nan"),
                          False, msg)

    if stature_sigma <= 0:
        return kept("depth from stature: off")
    if not (len(h) and np.isfinite(g0).all()):
        return kept("depth from stature: no key height or ground point measured; the keys' place kept")
    K, H = np.asarray(K, float), np.asarray(H_ground, float)
    R, t = camera_from_homography(K, H)
    C = (-R.T @ t)[:2]
    lam0 = float(np.linalg.norm(g0 - C))
    if lam0 < 1e-6:
        return kept("depth from stature: the ground point is under the camera; the keys' place kept")
    d = (g0 - C) / lam0

    def stature(lam: float) -> float:
        g = np.broadcast_to(C + lam * d, (len(h), 2))
        s = key_statures(K, H, g, h, nominal_height)
        s = s[np.isfinite(s) & (s > 0)]
        return float(np.exp(np.median(np.log(s)))) if len(s) else float("nan")

    s0 = stature(lam0)
    if not np.isfinite(s0):
        return kept("depth from stature: the keys' statures are not measured; the keys' place kept")
    lam_s = lam0 / s0
    for _ in range(max(0, int(iterations))):
        s = stature(lam_s)
        if not np.isfinite(s):
            return kept("depth from stature: the stature's distance leaves the camera's view; the keys' place kept")
        lam_s = lam_s / s
    # σ of the feet's distance: one pixel of the anchor's row, at the ground point, along the line of sight
    uv = apply_homography(H, g0[None, None])[0, 0]
    g1 = apply_homography(np.linalg.inv(H), np.array([[[uv[0], uv[1] + 1.0]]]))[0, 0]
    tan_e = float((-R.T @ t)[2]) / lam0
    if not tan_e > 1e-6:
        return kept("depth from stature: the camera is not above the ground; the keys' place kept")
    sigma_px = float(anchor_sigma_tan) / tan_e
    sf = abs(float(np.dot(g1 - g0, d))) * sigma_px
    ss = float(stature_sigma) * lam_s
    if not (np.isfinite(sf) and sf > 0 and np.isfinite(ss) and ss > 0):
        return kept("depth from stature: a σ is not finite; the keys' place kept")
    lam = (lam0 / sf ** 2 + lam_s / ss ** 2) / (1.0 / sf ** 2 + 1.0 / ss ** 2)
    g = C + lam * d
    return SightDepth(g, g - g0, lam0, lam_s, sf, ss, True,
                      f"depth from stature: the keys at {lam0:.2f} m (σ {sf:.2f} m from {sigma_px:.2f} px of "
                      f"the feet at {np.degrees(np.arctan(tan_e)):.1f}°), the standard body's size at {lam_s:.2f} m "
                      f"(σ {ss:.2f} m): {lam:.2f} m "
                      f"({100 * (lam - lam0):+.1f} cm along the line of sight)")
