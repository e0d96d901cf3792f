"""A picture to check an estimated camera by eye: a metric grid on the ground, the horizon, and a pole
of the person's stature standing at the person's feet, drawn over the reference frame.

If the camera is right, the grid lies flat on the ground with square cells of the stated size (a
paving stone, a parking bay or a person's stride, about 0.7 m, give a scale), the horizon runs along
the far end of level ground, and the pole is as tall as the person everywhere on the path.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

from ..camera import apply_homography
from .estimate import CameraEstimate, box_points

__all__ = ["draw_check_image"]


def _ground_extent(Hinv: np.ndarray, W: int, H: int, horizon_v: float) -> tuple[float, float, float, float, float]:
    """X range, Y range (metres) of the ground seen between the image bottom and just below the horizon,
    and the farthest Y drawn."""
    top = max(-0.5, horizon_v + 0.04 * H) if np.isfinite(horizon_v) else -0.5
    top = min(top, H - 2.0)
    uv = np.array([[0, H - 1], [W - 1, H - 1], [0, top], [W - 1, top], [(W - 1) / 2, top]], float)
    g = apply_homography(Hinv, uv)
    g = g[np.isfinite(g).all(axis=1)]
    if len(g) == 0:
        return -5, 5, 0, 10, 10
    y_far = float(np.clip(g[:, 1].max(), 1.0, 60.0))
    return float(g[:, 0].min()), float(g[:, 0].max()), float(max(0.0, g[:, 1].min())), y_far, y_far


def draw_check_image(image: np.ndarray, estimate: CameraEstimate, boxes: np.ndarray | None = None,
                     spacing_m: float | None = None) -> np.ndarray:
    """Draw the estimate over an image of its reference frame.

    Parameters
    ----------
    image : ndarray of shape (H, W, 3), uint8 BGR
        The reference frame (``estimate.ref_frame``) at the estimate's image size.
    estimate : CameraEstimate
        A successful estimate.
    boxes : ndarray of shape (T, 4), optional
        The person boxes the estimate came from: the feet of every inlier frame are marked (their
        path on the ground, mapped into the reference frame for a moving camera) and poles of the
        stature are drawn at a few of them.
    spacing_m : float, optional
        Grid cell size, metres; default 0.5 m when the visible ground is under 12 m deep, else 1 m.

    Returns
    -------
    ndarray of shape (H, W, 3), uint8 BGR
        A copy with the drawing (grid in white with the 5 m lines in yellow, horizon in magenta,
        feet in green, poles in cyan, a legend at the top).
    """
    if not estimate.success:
        raise ValueError(f"draw_check_image: the estimate failed, nothing to draw: {estimate.message}")
    img = np.ascontiguousarray(np.array(image, dtype=np.uint8, copy=True))
    Hh, W = img.shape[:2]
    if (W, Hh) != (estimate.width, estimate.height):
        raise ValueError(f"draw_check_image: the image is {W}x{Hh}, the estimate {estimate.width}x{estimate.height}")
    Hg = np.asarray(estimate.H_ground_ref, float)
    Hinv = np.linalg.inv(Hg)
    x0, x1, y0, y1, y_far = _ground_extent(Hinv, W, Hh, estimate.horizon_v)
    if spacing_m is None:
        spacing_m = 0.5 if (y1 - y0) < 12.0 else 1.0
    s = float(spacing_m)
    xs = np.arange(np.floor(x0 / s) * s, np.ceil(x1 / s) * s + s / 2, s)
    ys = np.arange(np.floor(y0 / s) * s, np.ceil(y1 / s) * s + s / 2, s)
    shade = img.copy()

    def line(p, q, colour, thick):
        t = np.linspace(0.0, 1.0, 60)[:, None]
        pts = apply_homography(Hg, p + t * (q - p))
        w = np.c_[p + t * (q - p), np.ones(len(t))] @ Hg[2]
        ok = np.isfinite(pts).all(axis=1) & (w * np.sign(Hg[2] @ [0, (y0 + y1) / 2, 1]) > 0)
        pts = pts[ok]
        if len(pts) > 1 and np.abs(pts).max() < 1e5:
            cv2.polylines(shade, [np.round(pts * 4).astype(np.int32)], False, colour, thick, cv2.LINE_AA, shift=2)

    for x in xs:
        major = abs(x / 5.0 - round(x / 5.0)) < 1e-6
        line(np.array([x, ys[0]]), np.array([x, ys[-1]]), (0, 220, 255) if major else (255, 255, 255), 1)
    for y in ys:
        major = abs(y / 5.0 - round(y / 5.0)) < 1e-6
        line(np.array([xs[0], y]), np.array([xs[-1], y]), (0, 220, 255) if major else (255, 255, 255), 1)
    img = cv2.addWeighted(shade, 0.7, img, 0.3, 0)

    # horizon: the image of the ground's line at infinity
    l = Hinv.T @ np.array([0.0, 0.0, 1.0])
    if abs(l[1]) > 1e-12:
        u = np.array([-0.5, W - 0.5])
        v = -(l[0] * u + l[2]) / l[1]
        cv2.line(img, (int(round(u[0])), int(round(v[0]))), (int(round(u[1])), int(round(v[1]))),
                 (255, 0, 255), 2, cv2.LINE_AA)
    if boxes is not None:
        boxes = np.asarray(boxes, float)
        head, foot = box_points(boxes)
        Hall = np.asarray(estimate.H_ground, float)
        inl = np.asarray(estimate.inliers, bool)
        idx = np.nonzero(inl & np.isfinite(foot).all(axis=1) & np.isfinite(Hall).all(axis=(1, 2)))[0]
        if len(idx):
            gf = np.array([apply_homography(np.linalg.inv(Hall[i]), foot[i][None])[0] for i in idx])
            uv = apply_homography(Hg, gf)
            for p in uv:
                if np.isfinite(p).all():
                    cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 2, (0, 200, 0), -1, cv2.LINE_AA)
            K, R, t = estimate.K, estimate.R, estimate.t
            for k in np.unique(np.linspace(0, len(idx) - 1, min(len(idx), 7)).round().astype(int)):
                X = np.array([[gf[k, 0], gf[k, 1], 0.0], [gf[k, 0], gf[k, 1], estimate.stature_m]])
                c = X @ R.T + t
                if (c[:, 2] <= 0).any():
                    continue
                q = (c @ K.T)[:, :2] / c[:, 2:3]
                cv2.line(img, tuple(np.round(q[0]).astype(int)), tuple(np.round(q[1]).astype(int)),
                         (255, 255, 0), 2, cv2.LINE_AA)
    text = [f"f {estimate.f_px:.0f} px  horizon v {estimate.horizon_v:.0f}  camera {estimate.camera_height_m:.2f} m",
            f"grid {s:g} m (yellow: 5 m)  pole {estimate.stature_m:.2f} m"]
    if estimate.assumed:
        text.append(f"ASSUMED, not estimated: {', '.join(estimate.assumed)}")
    scale = max(0.3, min(0.6, W / 1000))
    for i, tx in enumerate(text):
        y = int(15 * scale / 0.4 * (i + 1))
        cv2.putText(img, tx, (4, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, tx, (4, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return img
