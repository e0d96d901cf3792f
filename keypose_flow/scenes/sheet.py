"""Contact sheets of scenes: evenly spaced frames with the ground-truth markers projected by the
stored per-frame cameras (left side blue, right side red), key-posture frames flagged, and the
reference ground points of ``camera.yaml`` drawn on the reference frame."""
from __future__ import annotations

from typing import Any

from keypose_flow.lazy import cv2
import numpy as np

from ..camera import Camera, apply_homography
from ..mocap.markers import MARKER_NAMES

__all__ = ["MARKER_EDGES", "draw_markers", "contact_sheet", "pick_frames", "groundtruth_panel"]

_EDGE_NAMES = (("pelvis", "thorax"), ("thorax", "head"),
               ("thorax", "l_shoulder"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"),
               ("thorax", "r_shoulder"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
               ("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
               ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"))
#: marker index pairs joined by lines on the sheet
MARKER_EDGES = tuple((MARKER_NAMES.index(a), MARKER_NAMES.index(b)) for a, b in _EDGE_NAMES)
_LEFT, _RIGHT, _MID = (255, 160, 40), (40, 60, 255), (60, 230, 60)


def _side(name: str) -> tuple[int, int, int]:
    return _LEFT if name.startswith("l_") else _RIGHT if name.startswith("r_") else _MID


def draw_markers(img: np.ndarray, uv: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Draw 15 projected markers (15, 2) pixels and their skeleton lines on a copy of ``img``."""
    out = img.copy()
    s = 16
    p = np.round(uv * scale * s).astype(np.int64)
    if not np.isfinite(uv).all():
        return out
    for a, b in MARKER_EDGES:
        cv2.line(out, tuple(int(x) for x in p[a]), tuple(int(x) for x in p[b]),
                 _side(MARKER_NAMES[b]), 1, cv2.LINE_AA, shift=4)
    for i, q in enumerate(p):
        cv2.circle(out, (int(q[0]), int(q[1])), 2 * s, _side(MARKER_NAMES[i]), -1, cv2.LINE_AA, shift=4)
    return out


def pick_frames(n_frames: int, n: int) -> np.ndarray:
    """n frame indices spread evenly over 0 .. n_frames - 1."""
    return np.unique(np.linspace(0, n_frames - 1, min(n, n_frames)).round().astype(int))


def contact_sheet(scene: dict[str, Any], n: int = 8, columns: int = 4, scale: float = 1.0,
                  frames: np.ndarray | None = None, ground_points: np.ndarray | None = None
                  ) -> np.ndarray:
    """A contact sheet of a ``scene`` artefact.

    Parameters
    ----------
    scene : dict
        The ``scene`` artefact (``frames``, optional ``groundtruth`` with ``markers``, ``K``, ``R``,
        ``t``, ``key_frames``).
    n, columns : int
        Number of tiles and tiles per row.
    scale : float
        Tile size relative to the frames.
    frames : ndarray of shape (k,), int, optional
        Frames to show (default: n evenly spaced, including every key posture when there are at
        most n / 2 of them).
    ground_points : ndarray of shape (N, 2), optional
        Ground points (metres) drawn on the reference frame through ``H_ground_ref`` (when shown).

    Returns
    -------
    ndarray of shape (h, w, 3), uint8 BGR
    """
    F = scene["frames"]
    T = len(F)
    gt = scene.get("groundtruth") or {}
    keys = set(np.asarray(gt.get("key_frames", []), int).tolist())
    if frames is not None:
        idx = np.asarray(frames, int)
    elif 0 < len(keys) <= n // 2:
        # show every key posture, and fill the rest evenly
        rest = [i for i in pick_frames(T, n + len(keys)) if all(abs(i - k) > 2 for k in keys)]
        pick = np.linspace(0, len(rest) - 1, n - len(keys)).round().astype(int) if rest else []
        idx = np.unique(np.concatenate([np.asarray(sorted(keys), int), np.asarray(rest, int)[pick]]))
    else:
        idx = pick_frames(T, n)
    H, W = F.shape[1:3]
    th, tw = int(round(H * scale)), int(round(W * scale))
    tiles = []
    for i in idx:
        img = cv2.resize(F[i], (tw, th), interpolation=cv2.INTER_AREA) if scale != 1 else F[i].copy()
        if "markers" in gt and "R" in gt:
            K = gt["K"][i] if np.ndim(gt["K"]) == 3 else gt["K"]
            cam = Camera(K, gt["R"][i], gt["t"][i], W, H)
            uv, z = cam.project(gt["markers"][i])
            if (z > 0).all():
                img = draw_markers(img, uv, scale)
        if ground_points is not None and i == scene.get("ref_frame", 0):
            q = apply_homography(scene["H_ground_ref"], np.asarray(ground_points, float)) * scale
            for u, v in q:
                if np.isfinite(u):
                    cv2.drawMarker(img, (int(round(u)), int(round(v))), (0, 255, 255), cv2.MARKER_CROSS, 9, 1)
        label = f"{i}" + (" key" if i in keys else "")
        cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (0, 255, 255) if i in keys else (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(img)
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[r:r + columns], axis=1) for r in range(0, len(tiles), columns)]
    sheet = np.concatenate(rows, axis=0)
    title = f"{scene.get('name', '')}  {T} frames @ {scene.get('fps', 0):.4g} fps"
    bar = np.full((20, sheet.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, title, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, sheet], axis=0)


def _ground_grid(img: np.ndarray, H: np.ndarray, centre: np.ndarray, half: float = 5.0,
                 step: float = 1.0) -> np.ndarray:
    """Draw a metric ground grid (lines every ``step`` m within ``half`` m of ``centre``) through the
    ground -> pixel homography H (3, 3)."""
    out = img.copy()
    c = np.round(np.asarray(centre, float) / step) * step
    ticks = np.arange(-half, half + 1e-9, step)
    s = np.linspace(-half, half, 60)
    for k in ticks:
        for line in (np.c_[np.full_like(s, k), s], np.c_[s, np.full_like(s, k)]):
            q = apply_homography(H, line + c)
            w = np.c_[line + c, np.ones(len(s))] @ np.asarray(H)[2]
            q = q[(w > 0) & np.isfinite(q).all(axis=1)]
            if len(q) >= 2:
                cv2.polylines(out, [np.round(q * 16).astype(np.int32)], False, (0, 220, 255), 1,
                              cv2.LINE_AA, shift=4)
    return out


def groundtruth_panel(scene: dict[str, Any], i: int) -> np.ndarray:
    """One frame's ground truth side by side: the frame with the markers and a 1 m ground grid drawn
    through the true ``H_ground``, the background-only render, the person mask over the frame, and
    ``|frame - background|`` (x4).

    Returns
    -------
    ndarray of shape (20 + H, 4 W, 3), uint8 BGR
    """
    gt = scene.get("groundtruth")
    if not gt:
        raise ValueError("groundtruth_panel: the scene has no ground truth (a synthetic scene has)")
    F = scene["frames"][i]
    H, W = F.shape[:2]
    cam = Camera(gt["K"][i], gt["R"][i], gt["t"][i], W, H)
    uv, _ = cam.project(gt["markers"][i])
    a = _ground_grid(F, gt["H_ground"][i], gt["root_pos"][i, :2])
    a = draw_markers(a, uv)
    bg = gt["background"][i]
    m = gt["person_mask"][i]
    c = (F * 0.5).astype(np.uint8)
    c[m] = (0.4 * F[m] + 0.6 * np.array([60, 230, 60])).astype(np.uint8)
    d = np.clip(np.abs(F.astype(int) - bg.astype(int)).max(axis=2) * 4, 0, 255).astype(np.uint8)
    d = cv2.applyColorMap(d, cv2.COLORMAP_INFERNO)
    tiles = [a, bg.copy(), c, d]
    for t, name in zip(tiles, ("frame, markers, 1 m grid via H_ground", "background (no person)",
                               "person mask", "|frame - background| x4")):
        cv2.putText(t, name, (4, H - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(t, name, (4, H - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
    row = np.concatenate(tiles, axis=1)
    bar = np.full((20, row.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, f"{scene.get('name', '')}  frame {i}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, row], axis=0)
