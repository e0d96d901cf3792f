"""Small pictures of poses for people to look at: rendered body tiles and contact sheets.

Rendering uses the part-label renderer (:func:`keypose_flow.render.parts.render_labels`) with the
standard body, a fixed colour per part, and an orthographic-like distant camera.
"""
from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from ..body import BodyModel, standard_body
from ..camera import Camera, intrinsics, look_at
from ..render.parts import render_labels

__all__ = ["part_palette", "render_pose_tile", "contact_sheet"]


def part_palette(n_parts: int) -> np.ndarray:
    """A fixed BGR colour (n_parts + 1, 3) uint8 per label; 0 (background) is white."""
    hues = (np.arange(n_parts) * 37) % 180
    hsv = np.stack([hues, np.full(n_parts, 170), np.full(n_parts, 210)], -1).astype(np.uint8)
    bgr = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2BGR)[0]
    return np.concatenate([np.full((1, 3), 255, np.uint8), bgr], axis=0)


def render_pose_tile(joints: np.ndarray, view_azimuth: float, body: BodyModel | None = None,
                     size: tuple[int, int] = (120, 160), metres_tall: float = 2.0,
                     label: str | None = None, centre: np.ndarray | None = None) -> np.ndarray:
    """Render one pose as a BGR tile.

    Parameters
    ----------
    joints : ndarray of shape (B, 3)
        World joints, metres.
    view_azimuth : float
        Direction, about +z, from the person to the camera (radians).
    body : BodyModel, optional
        Defaults to :func:`keypose_flow.body.standard_body` with hands.
    size : (width, height)
        Tile size in pixels.
    metres_tall : float
        World height the tile covers.
    label : str, optional
        Text drawn in the top-left corner.
    centre : ndarray of shape (3,), optional
        World point at the tile's centre (default: below the root at mid-height).

    Returns
    -------
    ndarray of shape (height, width, 3), uint8 BGR
    """
    body = body or standard_body(hands=True)
    w, h = size
    c = np.array([joints[0, 0], joints[0, 1], metres_tall / 2.0]) if centre is None else np.asarray(centre)
    dist = 30.0
    eye = c + dist * np.array([np.cos(view_azimuth), np.sin(view_azimuth), 0.0])
    R, t = look_at(eye, c)
    f = h / metres_tall * dist
    cam = Camera(intrinsics(f, w, h), R, t, w, h)
    lab = render_labels(body.segments(joints), body.radii, cam)
    img = part_palette(body.n_parts)[lab]
    ground = cam.project(np.array([[c[0], c[1], 0.0]]))[0][0]
    gv = int(round(ground[1]))
    if 0 <= gv < h:
        img[gv, :] = (160, 160, 160)
    if label:
        cv2.putText(img, label, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def contact_sheet(tiles: Sequence[np.ndarray], columns: int, title: str | None = None,
                  highlight: Sequence[bool] | None = None) -> np.ndarray:
    """Arrange equal-size tiles in a grid (BGR uint8), optionally framing some in red."""
    tiles = [t.copy() for t in tiles]
    if highlight is not None:
        for t, hl in zip(tiles, highlight):
            if hl:
                cv2.rectangle(t, (0, 0), (t.shape[1] - 1, t.shape[0] - 1), (0, 0, 255), 2)
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for i, t in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = t
    if title:
        bar = np.full((18, sheet.shape[1], 3), 255, np.uint8)
        cv2.putText(bar, title, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        sheet = np.concatenate([bar, sheet], axis=0)
    return sheet
