"""Geometry of ground-plane homographies: camera pose from ``H_ground``, the horizon, interpolation.

``H_ground`` maps ground (X, Y, 1), metres, to pixels: ``H_ground ~ K [r1 r2 t]`` (DESIGN.md).
"""
from __future__ import annotations

import numpy as np

__all__ = ["camera_from_ground_homography", "camera_center_from_ground_homography",
           "horizon_line", "below_horizon_px", "interpolate_homographies", "ground_to_image_error",
           "height_parallax_px"]


def camera_from_ground_homography(H: np.ndarray, K: np.ndarray
                                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Recover the camera's rotation, translation and centre from a ground homography.

    ``K^-1 H = s [r1 r2 t]``: the scale ``|s|`` is the mean norm of the first two columns and its sign
    is the one that puts the camera above the ground (``C_z > 0``). ``R = [r1 r2 r1 x r2]`` is then
    projected onto the nearest rotation (SVD).

    Parameters
    ----------
    H : ndarray of shape (3, 3) or (T, 3, 3)
        Ground -> pixels, any scale.
    K : ndarray of shape (3, 3) or (T, 3, 3)
        Intrinsics, pixels.

    Returns
    -------
    R : ndarray of shape (..., 3, 3)
        World -> camera rotation.
    t : ndarray of shape (..., 3)
        World -> camera translation, metres.
    center : ndarray of shape (..., 3)
        Camera centre in world coordinates, metres.
    scale : ndarray of shape (...)
        The signed ``s`` with ``K^-1 H = s [r1 r2 t]`` (multiply ``H`` by ``sign(scale)`` to make the
        homogeneous coordinate of visible ground points positive).
    """
    H = np.asarray(H, float)
    K = np.asarray(K, float)
    if H.shape[-2:] != (3, 3) or K.shape[-2:] != (3, 3):
        raise ValueError(f"camera_from_ground_homography: H and K must be (..., 3, 3); got {H.shape}, {K.shape}")
    M = np.linalg.solve(K, H) if K.ndim == H.ndim else np.linalg.inv(K) @ H
    s = 0.5 * (np.linalg.norm(M[..., :, 0], axis=-1) + np.linalg.norm(M[..., :, 1], axis=-1))
    if np.any(s < 1e-12):
        raise ValueError("camera_from_ground_homography: degenerate homography (zero columns); "
                         "pass a ground -> pixel homography of a real camera")
    out = []
    for sign in (1.0, -1.0):
        ss = sign * s
        r1 = M[..., :, 0] / ss[..., None]
        r2 = M[..., :, 1] / ss[..., None]
        t = M[..., :, 2] / ss[..., None]
        r3 = np.cross(r1, r2)
        R0 = np.stack([r1, r2, r3], axis=-1)
        U, _, Vt = np.linalg.svd(R0)
        D = np.ones(U.shape[:-1])
        D[..., -1] = np.sign(np.linalg.det(U @ Vt))
        R = (U * D[..., None, :]) @ Vt
        C = -np.einsum("...ji,...j->...i", R, t)
        out.append((R, t, C, ss))
    up = out[0][2][..., 2] > 0
    R = np.where(up[..., None, None], out[0][0], out[1][0])
    t = np.where(up[..., None], out[0][1], out[1][1])
    C = np.where(up[..., None], out[0][2], out[1][2])
    scale = np.where(up, out[0][3], out[1][3])
    return R, t, C, scale


def camera_center_from_ground_homography(H: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera centre (..., 3), world metres, from ground homographies (..., 3, 3) and intrinsics."""
    return camera_from_ground_homography(H, K)[2]


def horizon_line(H: np.ndarray, K: np.ndarray) -> np.ndarray:
    """The image of the ground's line at infinity, oriented so that visible ground is on the + side.

    Parameters
    ----------
    H : ndarray of shape (..., 3, 3)
        Ground -> pixels.
    K : ndarray of shape (..., 3, 3)
        Intrinsics (only used to orient the line).

    Returns
    -------
    line : ndarray of shape (..., 3)
        ``(a, b, c)`` with ``a^2 + b^2 = 1``: ``a u + b v + c`` is the signed distance in pixels from
        the horizon, positive below it (on the visible ground).
    """
    H = np.asarray(H, float)
    scale = camera_from_ground_homography(H, K)[3]
    Hs = H * np.sign(scale)[..., None, None]
    line = np.linalg.inv(np.swapaxes(Hs, -1, -2))[..., :, 2]
    # l.(H g) = g_3 / lambda > 0 for visible ground; normalise to pixel distances
    n = np.linalg.norm(line[..., :2], axis=-1, keepdims=True)
    return line / np.maximum(n, 1e-300)


def below_horizon_px(H: np.ndarray, K: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Signed distance (N,) in pixels of image points (N, 2) below the horizon of ``H`` (3, 3)."""
    line = horizon_line(H, K)
    pts = np.asarray(pts, float).reshape(-1, 2)
    return pts @ line[:2] + line[2]


def _unit(H: np.ndarray) -> np.ndarray:
    H = np.asarray(H, float)
    return H / np.linalg.norm(H, axis=(-2, -1), keepdims=True)


def interpolate_homographies(H: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Fill the homographies of invalid frames from their valid neighbours.

    Each matrix is scaled to ``H[2, 2] = 1`` (or, when some ``H[2, 2]`` is close to 0, to unit Frobenius
    norm with the sign of its valid neighbour), then invalid frames between two valid ones are linearly
    interpolated in time; invalid frames before the first
    (after the last) valid frame copy it. The result is normalised to ``H[2, 2] = 1`` where possible.

    Parameters
    ----------
    H : ndarray of shape (T, 3, 3)
    valid : ndarray of shape (T,), bool

    Returns
    -------
    ndarray of shape (T, 3, 3)
    """
    H = np.asarray(H, float)
    valid = np.asarray(valid, bool)
    if H.ndim != 3 or valid.shape != H.shape[:1]:
        raise ValueError(f"interpolate_homographies: need H (T, 3, 3) and valid (T,); got {H.shape}, {valid.shape}")
    if not valid.any():
        return H.copy()
    idx = np.flatnonzero(valid)
    U = _unit(H[idx])
    if np.all(np.abs(U[:, 2, 2]) > 1e-3):
        U = U / U[:, 2:3, 2:3]
    # consistent signs along the valid frames
    for k in range(1, len(U)):
        if np.sum(U[k] * U[k - 1]) < 0:
            U[k] = -U[k]
    t = np.arange(H.shape[0])
    flat = U.reshape(len(idx), 9)
    out = np.stack([np.interp(t, idx, flat[:, c]) for c in range(9)], axis=1).reshape(-1, 3, 3)
    out[idx] = U
    den = out[:, 2:3, 2:3]
    ok = np.abs(den) > 1e-12
    return np.where(ok, out / np.where(ok, den, 1.0), out)


def ground_to_image_error(H_est: np.ndarray, H_true: np.ndarray, ground_xy: np.ndarray) -> np.ndarray:
    """Pixel distance between two ground -> image mappings at ground points.

    Parameters
    ----------
    H_est, H_true : ndarray of shape (T, 3, 3)
    ground_xy : ndarray of shape (T, N, 2) or (N, 2)
        Ground points, metres.

    Returns
    -------
    ndarray of shape (T, N)
        Pixels.
    """
    from keypose_flow.camera import apply_homography

    g = np.asarray(ground_xy, float)
    if g.ndim == 2:
        g = np.broadcast_to(g, (np.asarray(H_est).shape[0],) + g.shape)
    return np.linalg.norm(apply_homography(H_est, g) - apply_homography(H_true, g), axis=-1)


def height_parallax_px(H_a: np.ndarray, H_b: np.ndarray, K: np.ndarray, ground_xy: np.ndarray,
                       height: float) -> np.ndarray:
    """Parallax in view b of a point ``height`` above the ground that view a sees at ``ground_xy``.

    A point at height ``h`` on the ray of view a through the ground point X images in view a exactly
    where X does, so the ground homography cannot tell them apart there; in view b the two project
    ``d`` pixels apart. ``d`` (about proportional to the baseline and inversely to the distance) says
    whether a correspondence that fits the ground homography between a and b really is on the ground:
    only when ``d`` exceeds the fit's threshold would an object of that height have been rejected.

    Parameters
    ----------
    H_a, H_b : ndarray of shape (3, 3)
        Ground -> pixels of views a and b.
    K : ndarray of shape (3, 3)
    ground_xy : ndarray of shape (N, 2)
        Ground points, metres.
    height : float
        Height of the hypothetical off-plane point, metres (below the camera of view a).

    Returns
    -------
    d : ndarray of shape (N,)
        Pixels (NaN where a point is behind either camera).
    """
    Ra, ta, Ca, _ = camera_from_ground_homography(H_a, K)
    Rb, tb, _, _ = camera_from_ground_homography(H_b, K)
    xy = np.asarray(ground_xy, float).reshape(-1, 2)
    X = np.concatenate([xy, np.zeros((len(xy), 1))], 1)
    lam = 1.0 - float(height) / max(Ca[2], 1e-9)
    P = Ca + lam * (X - Ca)
    def proj(Y):
        c = Y @ Rb.T + tb
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (c @ np.asarray(K, float).T)[:, :2] / c[:, 2:3]
        uv[c[:, 2] <= 0] = np.nan
        return uv
    return np.linalg.norm(proj(P) - proj(X), axis=1)
