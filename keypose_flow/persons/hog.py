"""Dalal–Triggs HOG pedestrian detection in numpy.

OpenCV 5 moved ``cv2.HOGDescriptor`` out of the main package (into contrib), so
``opencv-python-headless`` >= 5 has no pedestrian detector. This module computes the same descriptor as
OpenCV's default ``HOGDescriptor`` (64×128 window, 16×16 blocks at an 8-pixel stride, 8×8 cells, 9
unsigned orientation bins, square-root gamma, Gaussian block weighting with σ = 4 px, trilinear
interpolation, L2-Hys normalisation clipped at 0.2) and scores it with the linear SVM of OpenCV's
``HOGDescriptor_getDefaultPeopleDetector()`` (Dalal & Triggs, CVPR 2005, trained on INRIA person),
whose 3781 coefficients ship in ``keypose_flow/data/hog_people_detector.npy`` (extracted from OpenCV
4.14, Apache 2.0). When ``cv2.HOGDescriptor`` exists (OpenCV 4), :func:`detect_people` can use it instead
(``backend="opencv"``); the two agree to within rounding on the descriptor (tests/video/test_persons.py).

Window layout (OpenCV's): blocks column by column (x outer, y inner), within a block the four cells x
outer, y inner, then the 9 bins.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["WIN_W", "WIN_H", "people_detector", "hog_blocks", "window_descriptor", "window_scores",
           "detect_people", "nms_boxes"]

WIN_W, WIN_H = 64, 128
CELL, NBINS = 8, 9
BLOCKS_X, BLOCKS_Y = WIN_W // CELL - 1, WIN_H // CELL - 1   # 7, 15
_DATA = Path(__file__).resolve().parents[1] / "data" / "hog_people_detector.npy"


@lru_cache(maxsize=1)
def people_detector() -> tuple[np.ndarray, float]:
    """The default people detector: weights (15, 7, 36) indexed [block y, block x, feature] and bias ρ."""
    d = np.load(_DATA)
    if d.shape != (BLOCKS_X * BLOCKS_Y * 36 + 1,):
        raise RuntimeError(f"{_DATA}: expected 3781 coefficients, got {d.shape}; reinstall the package")
    w = d[:-1].reshape(BLOCKS_X, BLOCKS_Y, 36).transpose(1, 0, 2)
    return np.ascontiguousarray(w), float(d[-1])


@lru_cache(maxsize=1)
def _block_weights() -> np.ndarray:
    """(4 quadrants (qy, qx), 4 cells (cx, cy), 8, 8): Gaussian × bilinear weight of each block pixel in
    each cell, split into the four 8×8 quadrants of the 16×16 block."""
    sigma = 4.0
    c = np.arange(16) - 8.0                            # OpenCV: i − blockSize/2
    g = np.exp(-(c[:, None] ** 2 + c[None, :] ** 2) / (2 * sigma ** 2))
    pos = (np.arange(16) + 0.5) / CELL - 0.5          # position in cell units
    i0 = np.floor(pos).astype(int)
    f = pos - i0
    lin = np.zeros((2, 16))                            # weight of pixel coordinate in cell 0 / cell 1
    for k in range(16):
        for cell, wgt in ((i0[k], 1 - f[k]), (i0[k] + 1, f[k])):
            if 0 <= cell < 2:
                lin[cell, k] += wgt
    W = np.zeros((2, 2, 4, 8, 8))
    for cx in range(2):
        for cy in range(2):
            full = g * lin[cy][:, None] * lin[cx][None, :]     # (y, x)
            for qy in range(2):
                for qx in range(2):
                    W[qy, qx, cx * 2 + cy] = full[qy * 8:(qy + 1) * 8, qx * 8:(qx + 1) * 8]
    return W


_SQRT_LUT = np.sqrt(np.arange(256, dtype=np.float32))


def _gradients(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude and orientation (bins, float in [0, 18); unsigned after mod 9) of the √-gamma image;
    the channel of largest magnitude per pixel (OpenCV's rule), central differences, reflect-101
    borders."""
    img = np.asarray(img)
    x = _SQRT_LUT[img] if img.dtype == np.uint8 else np.sqrt(np.asarray(img, np.float32))
    dx = cv2.Sobel(x, cv2.CV_32F, 1, 0, ksize=1, borderType=cv2.BORDER_REFLECT_101)
    dy = cv2.Sobel(x, cv2.CV_32F, 0, 1, ksize=1, borderType=cv2.BORDER_REFLECT_101)
    if x.ndim == 3 and x.shape[2] > 1:
        m2 = dx * dx + dy * dy
        gx, gy, best = dx[..., 0], dy[..., 0], m2[..., 0]
        for c in range(1, x.shape[2]):          # the first channel of largest magnitude wins (argmax)
            better = m2[..., c] > best
            gx = np.where(better, dx[..., c], gx)
            gy = np.where(better, dy[..., c], gy)
            best = np.where(better, m2[..., c], best)
        dx, dy = gx, gy
    elif x.ndim == 3:
        dx, dy = dx[..., 0], dy[..., 0]
    mag, ang = cv2.cartToPolar(dx, dy)                 # ang in [0, 2π)
    return mag, ang * np.float32(NBINS / np.pi)


def hog_blocks(img: np.ndarray) -> np.ndarray:
    """Normalised block histograms of a whole image on the 8-pixel grid.

    Parameters
    ----------
    img : ndarray of shape (H, W, 3) or (H, W), uint8

    Returns
    -------
    ndarray of shape (H // 8 − 1, W // 8 − 1, 36) float32
        Block (by, bx) covers pixels [8 by, 8 by + 16) × [8 bx, 8 bx + 16).
    """
    H, W = img.shape[:2]
    Hc, Wc = H // CELL, W // CELL
    img = img[:Hc * CELL, :Wc * CELL]
    mag, ang = _gradients(img)
    a = ang - 0.5
    b0 = np.floor(a).astype(np.int64)
    f = (a - b0).astype(np.float32)
    b0 %= NBINS
    b1 = (b0 + 1) % NBINS
    n = mag.size
    O = np.zeros((n, NBINS), np.float32)
    idx = np.arange(n)
    O[idx, b0.ravel()] = (mag * (1 - f)).ravel()
    O[idx, b1.ravel()] = (mag * f).ravel()                       # b1 != b0: no collision
    # cells as rows of 64 pixels: (Hc, Wc, bins, 64)
    Oc = O.reshape(Hc, CELL, Wc, CELL, NBINS).transpose(0, 2, 4, 1, 3).reshape(Hc, Wc, NBINS, CELL * CELL)
    Wq = _block_weights().astype(np.float32).reshape(16, CELL * CELL)   # (qy qx c, 64)
    # S[qy, qx, c, y, x, bin]: cell (y, x) weighted as quadrant (qy, qx) of a block, for block cell c
    S = (Oc @ Wq.T).reshape(Hc, Wc, NBINS, 2, 2, 4).transpose(3, 4, 5, 0, 1, 2)
    blocks = (S[0, 0, :, :-1, :-1] + S[0, 1, :, :-1, 1:] + S[1, 0, :, 1:, :-1] + S[1, 1, :, 1:, 1:])
    blocks = np.moveaxis(blocks, 0, 2).reshape(Hc - 1, Wc - 1, 36)
    # L2-Hys (OpenCV: 1 / (|v| + 0.1·36), clip 0.2, renormalise 1 / (|v| + 1e-3))
    n = np.sqrt((blocks * blocks).sum(-1, keepdims=True)) + 0.1 * 36
    blocks = np.minimum(blocks / n, 0.2)
    n = np.sqrt((blocks * blocks).sum(-1, keepdims=True)) + 1e-3
    return blocks / n


def window_descriptor(blocks: np.ndarray, by: int, bx: int) -> np.ndarray:
    """The 3780-vector of the window whose top-left block is (by, bx), in OpenCV's order."""
    win = blocks[by:by + BLOCKS_Y, bx:bx + BLOCKS_X]              # (15, 7, 36)
    return np.ascontiguousarray(win.transpose(1, 0, 2)).reshape(-1)


def window_scores(blocks: np.ndarray) -> np.ndarray:
    """Linear-SVM score of every window position: (Hb − 14, Wb − 6), window top-left at 8·(y, x) px."""
    w, rho = people_detector()
    Hb, Wb = blocks.shape[:2]
    ny, nx = Hb - BLOCKS_Y + 1, Wb - BLOCKS_X + 1
    if ny <= 0 or nx <= 0:
        return np.zeros((max(ny, 0), max(nx, 0)))
    acc = np.full((ny, nx), rho, np.float64)
    flat = blocks.reshape(Hb * Wb, 36)
    proj = (flat @ w.reshape(-1, 36).T.astype(np.float32)).reshape(Hb, Wb, BLOCKS_Y, BLOCKS_X)
    for i in range(BLOCKS_Y):
        for j in range(BLOCKS_X):
            acc += proj[i:i + ny, j:j + nx, i, j]
    return acc


def nms_boxes(boxes: np.ndarray, scores: np.ndarray, iou: float = 0.4) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression (intersection over the smaller box ≥ ``iou`` or
    IoU ≥ ``iou`` suppresses), best first."""
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    order = np.argsort(-np.asarray(scores, float))
    keep: list[int] = []
    area = np.prod(np.maximum(boxes[:, 2:] - boxes[:, :2], 0), axis=1)
    for i in order:
        if keep:
            k = np.asarray(keep)
            lt = np.maximum(boxes[k, :2], boxes[i, :2])
            rb = np.minimum(boxes[k, 2:], boxes[i, 2:])
            inter = np.prod(np.maximum(rb - lt, 0), axis=1)
            small = np.minimum(area[k], area[i])
            if np.any(inter / np.maximum(area[k] + area[i] - inter, 1e-9) >= iou) or \
                    np.any(inter / np.maximum(small, 1e-9) >= 0.7):
                continue
        keep.append(int(i))
    return np.asarray(keep, int)


def detect_people(img: np.ndarray, scale_step: float = 1.1, hit_threshold: float = 0.0,
                  min_height: float = 0.0, max_height: float = np.inf, pad: int = 16,
                  backend: str = "numpy") -> tuple[np.ndarray, np.ndarray]:
    """People in one image: sliding 64×128 windows over an image pyramid, the default people SVM, NMS.

    Parameters
    ----------
    img : ndarray of shape (H, W, 3) uint8 BGR (or (H, W))
    scale_step : float
        Pyramid factor between levels (> 1).
    hit_threshold : float
        SVM score a window must exceed.
    min_height, max_height : float
        Window heights (pixels of ``img``) searched: levels whose window falls outside are skipped.
    pad : int
        Reflected border added around each level so people at the edges are found, pixels.
    backend : {"numpy", "opencv"}
        "opencv" uses ``cv2.HOGDescriptor`` (OpenCV 4 only).

    Returns
    -------
    boxes : ndarray of shape (N, 4)
        (u0, v0, u1, v1) of the windows, pixels of ``img`` (a window is ~1.33× the person's height).
    scores : ndarray of shape (N,)
        SVM scores minus ``hit_threshold`` (> 0).
    """
    if scale_step <= 1.0:
        raise ValueError(f"detect_people: scale_step must be > 1, got {scale_step}")
    if backend == "opencv":
        if not hasattr(cv2, "HOGDescriptor"):
            raise ValueError("detect_people: this OpenCV has no HOGDescriptor (OpenCV >= 5 moved it to "
                             "contrib); use backend='numpy'")
        hog = cv2.HOGDescriptor()
        hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        r, w = hog.detectMultiScale(img, hitThreshold=hit_threshold, winStride=(8, 8), padding=(16, 16),
                                    scale=scale_step)
        r = np.asarray(r, float).reshape(-1, 4)
        boxes = np.c_[r[:, :2], r[:, :2] + r[:, 2:]]
        return boxes, np.ravel(w).astype(float)
    if backend != "numpy":
        raise ValueError(f"detect_people: backend must be 'numpy' or 'opencv', got {backend!r}")
    H, W = img.shape[:2]
    all_b, all_s = [], []
    s = 1.0
    while True:
        h_win = WIN_H * s
        if H / s < WIN_H * 0.8 or W / s < WIN_W * 0.8:
            break
        if min_height <= h_win <= max_height:
            lvl = img if s == 1.0 else cv2.resize(img, (max(int(round(W / s)), 1), max(int(round(H / s)), 1)),
                                                  interpolation=cv2.INTER_LINEAR)
            lvl = cv2.copyMakeBorder(lvl, pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
            sc = window_scores(hog_blocks(lvl)) - hit_threshold
            ys, xs = np.nonzero(sc > 0)
            if len(ys):
                u0 = (xs * CELL - pad) * s
                v0 = (ys * CELL - pad) * s
                all_b.append(np.c_[u0, v0, u0 + WIN_W * s, v0 + WIN_H * s])
                all_s.append(sc[ys, xs])
        s *= scale_step
    if not all_b:
        return np.zeros((0, 4)), np.zeros(0)
    boxes, scores = np.concatenate(all_b), np.concatenate(all_s)
    keep = nms_boxes(boxes, scores)
    return boxes[keep], scores[keep]
