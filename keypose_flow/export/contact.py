"""Contact sheet: a grid of thumbnails of chosen frames, each labelled with its frame number."""
from __future__ import annotations

from typing import Sequence

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["pick_frames", "contact_sheet", "person_crops"]


def pick_frames(n_frames: int, n: int, valid: np.ndarray | None = None) -> np.ndarray:
    """``n`` frame indices spread evenly over the valid frames (all frames if none is valid)."""
    idx = np.arange(n_frames)
    if valid is not None and np.asarray(valid, bool).any():
        idx = idx[np.asarray(valid, bool)]
    n = min(n, len(idx))
    if n <= 0:
        return np.zeros(0, int)
    return idx[np.round(np.linspace(0, len(idx) - 1, n)).astype(int)]


def contact_sheet(images: np.ndarray, indices: Sequence[int], cols: int = 6, thumb_width: int = 160,
                  labels: Sequence[str] | None = None, gap: int = 2) -> np.ndarray:
    """Tile thumbnails of ``images[indices]`` in a grid.

    Parameters
    ----------
    images : ndarray of shape (T, H, W, 3) uint8 BGR
    indices : sequence of int
        Frames to show, in order.
    cols : int
        Thumbnails per row.
    thumb_width : int
        Width of a thumbnail, pixels (height keeps the aspect ratio).
    labels : sequence of str, optional
        Caption per thumbnail (default: ``"t=<frame>"``).
    gap : int
        Pixels between thumbnails (white).

    Returns
    -------
    ndarray of shape (rows * (th + gap) - gap, cols * (thumb_width + gap) - gap, 3) uint8 BGR
    """
    idx = [int(i) for i in indices]
    if not idx:
        raise ValueError("contact_sheet: no frame to show; pass at least one index")
    H, W = images.shape[1:3]
    tw = int(thumb_width)
    th = max(1, int(round(H * tw / W)))
    cols = max(1, min(cols, len(idx)))
    rows = (len(idx) + cols - 1) // cols
    sheet = np.full((rows * (th + gap) - gap, cols * (tw + gap) - gap, 3), 255, np.uint8)
    for k, i in enumerate(idx):
        r, c = divmod(k, cols)
        thumb = cv2.resize(images[i], (tw, th), interpolation=cv2.INTER_AREA)
        text = labels[k] if labels is not None else f"t={i}"
        cv2.rectangle(thumb, (0, 0), (8 + 7 * len(text), 14), (0, 0, 0), -1)
        cv2.putText(thumb, text, (3, 11), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
        y, x = r * (th + gap), c * (tw + gap)
        sheet[y:y + th, x:x + tw] = thumb
    return sheet


def person_crops(images: np.ndarray, uv: np.ndarray, size: tuple[int, int] = (160, 120),
                 margin: float = 0.25) -> np.ndarray:
    """Crop each image around a projected person and resize the crops to one size.

    Parameters
    ----------
    images : ndarray of shape (N, H, W, 3) uint8
    uv : ndarray of shape (N, J, 2)
        Projected markers (pixels) of the person in each image; non-finite ones are ignored.
    size : (height, width)
        Size of every crop, pixels; the crop box has this aspect ratio.
    margin : float
        Extra height added above and below the person, fraction of the person's height.

    Returns
    -------
    ndarray of shape (N, height, width, 3) uint8
        Crops (areas outside the image are black). An image without any finite marker is resized whole.
    """
    h_out, w_out = size
    N, H, W = images.shape[:3]
    out = np.zeros((N, h_out, w_out, 3), np.uint8)
    for i in range(N):
        p = uv[i][np.isfinite(uv[i]).all(axis=1)]
        if len(p) == 0:
            out[i] = cv2.resize(images[i], (w_out, h_out), interpolation=cv2.INTER_AREA)
            continue
        (u0, v0), (u1, v1) = p.min(0), p.max(0)
        bh = max(v1 - v0, 8.0) * (1 + 2 * margin)
        bw = max(bh * w_out / h_out, (u1 - u0) * 1.2)
        bh = bw * h_out / w_out
        cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        s = w_out / bw
        A = np.array([[s, 0, w_out / 2 - s * cu], [0, s, h_out / 2 - s * cv]])
        out[i] = cv2.warpAffine(images[i], A, (w_out, h_out), flags=cv2.INTER_AREA,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    return out
