"""Pictures of hypotheses for a person to check: the best templates drawn over the frames."""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

from .templates import TemplateBank

__all__ = ["draw_hypothesis", "hypotheses_sheet"]

_COLOURS = [(0, 0, 255), (0, 200, 255), (0, 255, 0), (255, 128, 0), (255, 0, 255)]


def draw_hypothesis(img: np.ndarray, bank: TemplateBank, template: int, u: float, v: float,
                    colour=(0, 0, 255), resize: float = 1.0, slot: int = 1) -> np.ndarray:
    """Draw one template's contour points (slot ``slot``: 0, 1, 2 = t−1, t, t+1) at ground anchor
    (u, v) of an image (in place; returns it). ``resize`` is the detector's frame scale."""
    p = bank.points
    lo, hi = p.start[template], p.start[template + 1]
    sel = (p.channel[lo:hi] // bank.n_bins) == slot
    x = (u + 0.5) * resize - 0.5 + p.dx[lo:hi][sel]
    y = (v + 0.5) * resize - 0.5 + p.dy[lo:hi][sel]
    x = np.round((x + 0.5) / resize - 0.5).astype(int)
    y = np.round((y + 0.5) / resize - 0.5).astype(int)
    r = max(1, int(round(1.0 / resize)))
    for xi, yi in zip(x.tolist(), y.tolist()):  # a few dozen contour points
        cv2.circle(img, (xi, yi), r, colour, -1)
    cv2.drawMarker(img, (int(round(u)), int(round(v))), colour, cv2.MARKER_CROSS, 6 * r, r)
    return img


def hypotheses_sheet(frames: np.ndarray, hyp: dict, bank: TemplateBank, frame_ids, top: int = 3,
                     columns: int = 6, tile_width: int = 200, resize: float = 1.0,
                     truth: dict | None = None) -> np.ndarray:
    """A contact sheet of frames with their ``top`` best hypotheses drawn (best in red).

    Parameters
    ----------
    frames : ndarray (T, H, W, 3) uint8 BGR
    hyp : dict
        Hypotheses artefact.
    bank : TemplateBank
    frame_ids : sequence of int
    top : int
    columns : int
    tile_width : int
        Pixels per tile.
    resize : float
        The detector's ``resize`` (template offsets are in resized pixels).
    truth : dict, optional
        ``{frame: label}`` written on the tiles (e.g. the true key postures).

    Returns
    -------
    ndarray (h, w, 3) uint8 BGR
    """
    names = [str(n) for n in np.asarray(hyp["key_names"]).tolist()]
    tiles = []
    for f in frame_ids:
        img = frames[f].copy()
        sel = np.flatnonzero(np.asarray(hyp["frame"]) == f)
        sel = sel[np.argsort(-np.asarray(hyp["score"])[sel])][:top]
        for r, i in enumerate(sel[::-1]):
            rank = len(sel) - 1 - r
            draw_hypothesis(img, bank, int(hyp["template"][i]), float(hyp["u"][i]),
                            float(hyp["v"][i]), _COLOURS[rank % len(_COLOURS)], resize)
        s = tile_width / img.shape[1]
        img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        lines = [f"t={f}"] + [f"{names[int(hyp['key'][i])]} {np.rad2deg(hyp['view_angle'][i]):.0f}"
                              f" d={hyp['distance'][i]:.1f}" for i in sel]
        if truth and f in truth:
            lines[0] += f" [{truth[f]}]"
        band = np.zeros((13 * (top + 1) + 3, img.shape[1], 3), np.uint8)
        for k, txt in enumerate(lines):
            col = (255, 255, 255) if k == 0 else _COLOURS[(k - 1) % len(_COLOURS)]
            cv2.putText(band, txt, (3, 12 + 13 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.38, col, 1,
                        cv2.LINE_AA)
        img = np.vstack([band, img])
        tiles.append(img)
    if not tiles:
        raise ValueError("hypotheses_sheet: no frames given")
    h = max(t.shape[0] for t in tiles)
    tiles = [cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT) for t in tiles]
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    return np.vstack(rows)
