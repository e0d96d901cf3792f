"""The scene's camera decides the template bank: elevation, perspective distance and scales.

A template is the standard body rendered by a virtual camera (:func:`keypose_flow.detect.templates.view_camera`)
``camera_distance`` metres away horizontally and raised by ``elevation`` above the body's mid-height
(``nominal_height / 2``), with ``height_px / nominal_height`` pixels per metre at the person. A fixed
bank (elevations 0–15°, 8 m) fits a camera at about the person's height some way off; a camera that looks
down on a golfer 4 m away sees another silhouette, and the template's ground anchor then lands a few pixels
off — centimetres of depth (#17: at 12° below the horizon, 1 cm of anchor height is 4.7 cm of depth).

With the scene's intrinsics ``K`` and ground homography ``H`` (ground (X, Y, 1) -> pixels of the reference
frame; ``camera.yaml`` or the automatic estimate of :mod:`keypose_flow.calibration`) the camera's pose
is known up to nothing: ``[r1 r2 t] = K⁻¹H / ‖K⁻¹h₁‖`` (:func:`camera_from_homography`). Where the person
stands in the image is found from the frames (:func:`person_foot_pixel`: the bottom centre of what
moves below the horizon in a static camera's clip, else the image's lower centre); the ground point under it gives

- the horizontal distance ``d`` from the camera and the camera's height ``C_z`` above the ground:
  ``elevation = atan((C_z − nominal_height / 2) / d)`` and ``camera_distance = d`` (the virtual camera
  then sees the body from where the real one does, perspective included);
- the template heights: a body of stature ``s`` (in units of the standard body) at depth ``Z`` (camera
  z of its mid-height point) fills ``f · nominal_height · s / Z`` pixels of window height, for ``s`` in
  ``stature_range``; the scales run from the smallest to the largest of these in steps of
  ``scale_step`` (times ``image_scale``, the detector's resize).

:func:`camera_bank_config` returns the :class:`~keypose_flow.detect.templates.BankConfig` with those
fields replaced and :class:`BankGeometry` says what was found.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

__all__ = ["BankGeometry", "camera_from_homography", "ground_mask", "person_foot_pixel", "bank_geometry", "camera_bank_config"]


@dataclass(frozen=True)
class BankGeometry:
    """What the camera says about the person the templates must match.

    Attributes
    ----------
    foot_uv : (float, float)
        Pixel (reference frame, the scene's pixels) under the person's feet.
    foot_source : str
        ``"motion"`` (bottom of what moves in the clip) or ``"image"`` (the image's lower centre).
    ground_xy : (float, float)
        The ground point there, metres.
    camera_height : float
        Camera centre above the ground, metres.
    distance : float
        Horizontal distance from the camera to the ground point, metres.
    elevation_deg : float
        Angle under which the camera sees the body's mid-height point (``nominal_height / 2``), degrees
        (positive: looking down).
    feet_elevation_deg : float
        Angle under which it sees the feet, degrees.
    height_px : (float, float)
        Smallest and largest template window height expected, pixels of the detector's image.
    """

    foot_uv: tuple
    foot_source: str
    ground_xy: tuple
    camera_height: float
    distance: float
    elevation_deg: float
    feet_elevation_deg: float
    height_px: tuple


def camera_from_homography(K: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World -> camera rotation and translation of a camera from its intrinsics and ground homography.

    Parameters
    ----------
    K : ndarray of shape (3, 3)
        Intrinsics, pixels.
    H : ndarray of shape (3, 3)
        Ground (X, Y, 1) -> pixels.

    Returns
    -------
    R : ndarray of shape (3, 3)
        The nearest rotation to ``[r1 r2 r1×r2]`` (SVD), with the sign that puts the camera above the ground.
    t : ndarray of shape (3,)
        Metres.

    Raises
    ------
    ValueError
        When ``H`` is singular or does not map the ground to the image of ``K``.
    """
    M = np.linalg.solve(np.asarray(K, float), np.asarray(H, float))
    n = np.linalg.norm(M[:, 0])
    if not np.isfinite(n) or n <= 1e-12:
        raise ValueError("camera_from_homography: the ground homography is singular; check camera.yaml's "
                         "ground points (or the calibration estimate)")
    M = M / n
    for sign in (1.0, -1.0):
        r1, r2, t = sign * M[:, 0], sign * M[:, 1], sign * M[:, 2]
        R = np.column_stack([r1, r2, np.cross(r1, r2)])
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        if np.linalg.det(R) < 0:
            continue
        C = -R.T @ t
        if C[2] > 0 and t[2] > 0:          # above the ground, the ground's origin in front
            return R, t
    raise ValueError("camera_from_homography: no camera above the ground maps the ground this way; check "
                     "the ground points of camera.yaml (image and ground coordinates in the same order)")


def ground_mask(H: np.ndarray, width: int, height: int, margin: float = 0.03) -> np.ndarray:
    """(height, width) bool: the pixels that see the ground in front of the camera, at least ``margin`` ×
    height below the horizon (the image of the ground's line at infinity, ``H⁻ᵀ (0, 0, 1)``)."""
    Hinv = np.linalg.inv(np.asarray(H, float))
    line = Hinv[2]                                   # w of the ground point of pixel (u, v, 1)
    vv, uu = np.mgrid[0:height, 0:width]
    w = line[0] * uu + line[1] * vv + line[2]
    ref = float(np.sign(line @ np.asarray(H, float) @ np.array([0.0, 0.0, 1.0])))   # the ground origin's side
    # distance below the horizon in pixels: w / |dw/dv| when the horizon is not vertical
    slope = max(abs(line[1]), 1e-12)
    return (ref * w / slope) > margin * height


def person_foot_pixel(frames: np.ndarray, n_samples: int = 32, threshold: float = 20.0,
                      min_count: float = 0.1, min_fraction: float = 0.002, ground: np.ndarray | None = None,
                      max_aspect: float = 3.0) -> tuple[float, float] | None:
    """The bottom centre (u, v) of what moves in a static camera's clip (the person), or None.

    Up to ``n_samples`` frames spread over the clip, smoothed (5×5 Gaussian, against sensor noise), are
    compared with their per-pixel median (the background); a pixel moves when its grey level differs by
    more than ``threshold`` in at least ``min_count`` of them (and at least two). The largest connected
    region of moving pixels (after a 3×3 opening and a 7×7 closing) at most ``max_aspect`` times as wide
    as tall (any region when none is) is the person (with the club, for a golfer); its bottom row (the
    98th percentile of its rows, so a stray pixel does not count) and its median column are returned.
    The width rule keeps out the drifting light on a far band of ground under the horizon (stress scene
    g05: a 301 × 21 px band outweighed the golfer's 57 × 88 px and put him 46 m away).

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) or (T, H, W), uint8
    n_samples : int
    threshold : float
        Grey levels.
    min_count : float
        Fraction of the sampled frames.
    min_fraction : float
        The region must cover at least this fraction of the image, else None.
    ground : ndarray of shape (H, W) bool, optional
        Only these pixels count (:func:`ground_mask`: below the horizon, where the feet are; drifting
        sky and far background stay out).
    max_aspect : float
        Widest region kept as a person, width / height.

    Returns
    -------
    (u, v) pixels, or None (too few frames, nothing moves).
    """
    import cv2

    frames = np.asarray(frames)
    T = frames.shape[0]
    if T < 3:
        return None
    idx = np.unique(np.linspace(0, T - 1, min(n_samples, T)).round().astype(int))
    g = np.stack([cv2.GaussianBlur(cv2.cvtColor(frames[i], cv2.COLOR_BGR2GRAY) if frames.ndim == 4 else frames[i],
                                   (5, 5), 0) for i in idx]).astype(np.int16)
    bg = np.median(g, axis=0)
    moving = (np.abs(g - bg[None]) > threshold).sum(axis=0) >= max(2, int(np.ceil(min_count * len(idx))))
    if ground is not None:
        moving &= np.asarray(ground, bool)
    m = moving.astype(np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((7, 7), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n < 2:
        return None
    area = stats[1:, cv2.CC_STAT_AREA].astype(float)
    # a person (with a club) is not much wider than tall: a wide flat region is the light drifting on
    # a far band of ground, not a body (kept as the last resort)
    upright = stats[1:, cv2.CC_STAT_WIDTH] <= max_aspect * stats[1:, cv2.CC_STAT_HEIGHT]
    best = 1 + int(np.argmax(np.where(upright, area, -1.0) if upright.any() else area))
    if stats[best, cv2.CC_STAT_AREA] < min_fraction * m.size:
        return None
    vs, us = np.nonzero(labels == best)
    return float(np.median(us)), float(np.percentile(vs, 98))


def bank_geometry(K: np.ndarray, H: np.ndarray, width: int, height: int, foot_uv=None,
                  nominal_height: float = 1.75, stature_range: tuple[float, float] = (0.88, 1.15),
                  image_scale: float = 1.0) -> BankGeometry:
    """Elevation, distance and template heights for a person standing at ``foot_uv``.

    Parameters
    ----------
    K, H : ndarray of shape (3, 3)
        Intrinsics and ground homography of the scene's pixels.
    width, height : int
        Image size, pixels.
    foot_uv : (float, float), optional
        Pixel under the person's feet; default the image's lower centre (u = W/2, v = 0.8 H).
    nominal_height : float
        Metres that map to a template's window height (``BankConfig.nominal_height``).
    stature_range : (float, float)
        Statures the bank must match, in units of the standard body.
    image_scale : float
        The detector's resize of the frames (template heights are in its pixels).

    Returns
    -------
    BankGeometry
    """
    from ..camera import Camera, apply_homography

    R, t = camera_from_homography(K, H)
    cam = Camera(np.asarray(K, float), R, t, int(width), int(height))
    C = cam.center
    src = "image" if foot_uv is None else "motion"
    uv = np.array([0.5 * width, 0.8 * height]) if foot_uv is None else np.asarray(foot_uv, float)
    g = apply_homography(np.linalg.inv(np.asarray(H, float)), uv[None, None])[0, 0]
    d = float(np.hypot(*(g - C[:2])))
    if not np.isfinite(d) or d < 0.5:
        raise ValueError(f"bank_geometry: the pixel {uv.round(1).tolist()} under the person maps to a ground "
                         f"point {d:.2f} m from the camera; check the scene's ground homography")
    mid = np.array([g[0], g[1], 0.5 * nominal_height])
    _, z = cam.project(mid)
    f = 0.5 * (K[0, 0] + K[1, 1])
    h = f * nominal_height / float(z) * np.asarray(stature_range, float) * image_scale
    return BankGeometry(foot_uv=(float(uv[0]), float(uv[1])), foot_source=src, ground_xy=(float(g[0]), float(g[1])),
                        camera_height=float(C[2]), distance=d,
                        elevation_deg=float(np.degrees(np.arctan2(C[2] - 0.5 * nominal_height, d))),
                        feet_elevation_deg=float(np.degrees(np.arctan2(C[2], d))),
                        height_px=(float(h[0]), float(h[1])))


def camera_bank_config(cfg, geometry: BankGeometry, elevation_spread_deg: float = 2.0):
    """``cfg`` (a :class:`~keypose_flow.detect.templates.BankConfig`) with the camera's geometry.

    ``elevation_min_deg`` / ``elevation_max_deg`` become the geometry's elevation ∓ ``elevation_spread_deg``,
    ``camera_distance`` its distance (at least 1.5 m), ``base_height`` the smallest expected window
    height and ``n_scales`` enough steps of ``cfg.scale_step`` to reach the largest.
    """
    lo, hi = geometry.height_px
    step = float(cfg.scale_step)
    n = int(np.ceil(np.log(hi / lo) / np.log(step) - 1e-9)) + 1 if step > 1 else 1
    return dataclasses.replace(cfg, elevation_min_deg=geometry.elevation_deg - elevation_spread_deg,
                               elevation_max_deg=geometry.elevation_deg + elevation_spread_deg,
                               camera_distance=max(geometry.distance, 1.5),
                               base_height=max(int(round(lo)), 8), n_scales=max(n, 1))
