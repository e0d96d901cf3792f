"""Synthetic shapes with a known answer for the detector's core tests."""
from __future__ import annotations

import cv2
import numpy as np

from keypose_flow.detect.chamfer import build_point_set
from keypose_flow.detect.contour import silhouette_contour
from keypose_flow.detect.templates import TemplateBank


def stick_figure(h: int, spread: float = 0.1) -> tuple[np.ndarray, tuple[int, int]]:
    """A person-like mask of height ``h`` pixels whose legs open by ``spread``; returns the mask
    and its ground anchor (x, y) (between the feet)."""
    m = np.zeros((h + 12, h + 12), np.uint8)
    c = h // 2 + 6
    cv2.ellipse(m, (c, int(h * 0.1) + 6), (max(2, int(h * .07)), max(2, int(h * .09))), 0, 0, 360, 1, -1)
    cv2.rectangle(m, (c - int(h * .11), int(h * .2) + 6), (c + int(h * .11), int(h * .55) + 6), 1, -1)
    lw = max(2, int(h * .07))
    cv2.line(m, (c - int(h * .05), int(h * .55) + 6), (c - int(h * spread * 2.5), h + 6), 1, lw)
    cv2.line(m, (c + int(h * .05), int(h * .55) + 6), (c + int(h * spread * 2.5), h + 6), 1, lw)
    cv2.line(m, (c - int(h * .1), int(h * .22) + 6), (c - int(h * .3), int(h * .45) + 6), 1, lw)
    return m.astype(bool), (c, h + 6)


def clutter_frame(rng: np.random.Generator, shape=(240, 320), n_lines=15) -> np.ndarray:
    H, W = shape
    img = cv2.GaussianBlur(rng.integers(0, 255, (H, W, 3)).astype(np.uint8), (0, 0), 3)
    for _ in range(n_lines):
        p = tuple(int(v) for v in rng.integers(0, [W, H]))
        q = tuple(int(v) for v in rng.integers(0, [W, H]))
        cv2.line(img, p, q, tuple(int(c) for c in rng.integers(0, 255, 3)), 2)
    return img


def paste(img: np.ndarray, mask: np.ndarray, anchor_in_mask, at, colour=(200, 60, 30)) -> None:
    ys, xs = np.nonzero(mask)
    ys = ys - anchor_in_mask[1] + at[1]
    xs = xs - anchor_in_mask[0] + at[0]
    ok = (ys >= 0) & (ys < img.shape[0]) & (xs >= 0) & (xs < img.shape[1])
    img[ys[ok], xs[ok]] = colour


def toy_bank(heights=(60, 70, 80, 90, 100), spreads=(0.05, 0.1, 0.15), n_bins=8, n_pts=40
             ) -> TemplateBank:
    """A bank of stick figures; key posture 0 has the legs opening through (spread −, 0, +)."""
    DX, DY, CH, W = [], [], [], []
    for h in heights:
        dx, dy, ch = [], [], []
        for slot, sp in enumerate(spreads):
            m, a = stick_figure(h, sp)
            xy, b = silhouette_contour(m, n_bins, n_pts)
            dx.append(xy[:, 0] - a[0]); dy.append(xy[:, 1] - a[1]); ch.append(slot * n_bins + b)
        DX.append(np.concatenate(dx)); DY.append(np.concatenate(dy)); CH.append(np.concatenate(ch))
        W.append(np.ones(len(DX[-1])))
    pts = build_point_set(DX, DY, CH, W, 3 * n_bins, 48)
    N = len(heights)
    z = np.zeros(N)
    return TemplateBank(points=pts, weight_uniform=pts.weight.copy(), p_fg=np.full(len(pts.dx), 0.5), key=np.zeros(N, int),
                        view=np.zeros(N, int), view_angle=np.full(N, np.pi / 2),
                        scale=np.arange(N), height_px=np.asarray(heights, float),
                        window=np.stack([np.asarray(heights) * 0.8, heights], 1).astype(int),
                        bbox=np.array([[d.min(), e.min(), d.max(), e.max()] for d, e in zip(DX, DY)]),
                        alpha=np.zeros((N, 2)), phase=z, elevation=z, sample=np.zeros(N, int),
                        joints=np.zeros((N, 2, 3)), posture_heading=z, n_bins=n_bins, activity="toy",
                        weights="uniform", key_names=("open",), view_angles=(np.pi / 2,))
