"""Fast part-label rendering of tapered cylinders (painter's algorithm, OpenCV polygon fill).

A body is a set of P parts, each a tapered cylinder between two 3-D end points with a radius at each
end. Its image outline is approximated by the convex hull of the two projected end discs, filled with
sub-pixel precision and drawn far-to-near, so nearer parts cover farther ones. This is the inner loop
of template rendering and of the refiner's likelihood; the synthetic world uses its own z-buffered
renderer for exact self-occlusion.

Label maps are ``uint8`` with ``BACKGROUND = 0``; part ``p`` is drawn with value ``p + 1``.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..camera import Camera

__all__ = ["BACKGROUND", "project_parts", "render_labels", "render_silhouette", "parts_bbox"]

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
