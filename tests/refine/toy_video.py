"""A toy moving-camera video for the background and likelihood tests: a textured plane seen through
known homographies, with a coloured blob (the "person") moving over it."""
from __future__ import annotations

import cv2
import numpy as np


def texture(rng: np.random.Generator, size: int = 600) -> np.ndarray:
    """A smooth random colour texture with some sharp shapes, (size, size, 3) uint8 BGR."""
    low = rng.random((size // 20, size // 20, 3)).astype(np.float32)
    img = cv2.resize(low, (size, size), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img * 200 + 30, 0, 255).astype(np.uint8)
    for _ in range(60):
        c = tuple(int(v) for v in rng.integers(0, 256, 3))
        p = rng.integers(0, size, 2)
        cv2.rectangle(img, tuple(int(v) for v in p), tuple(int(v) for v in p + rng.integers(5, 40, 2)),
                      c, -1)
    return img


def toy_video(T: int = 40, w: int = 160, h: int = 120, moving: bool = True, seed: int = 0):
    """Frames (T, h, w, 3) uint8, true backgrounds (T, h, w, 3), person masks (T, h, w) and
    H_pair (T, 3, 3) (frame t-1 -> t)."""
    rng = np.random.default_rng(seed)
    tex = texture(rng)
    Hs = []
    for t in range(T):
        a = 0.01 * t if moving else 0.0
        tx = 100 + (3.0 * t if moving else 0.0)
        ty = 120 + (1.0 * t if moving else 0.0)
        s = 1.0 + (0.004 * t if moving else 0.0)
        # texture -> frame: frame = A @ texture with rotation a, scale s, offset (-tx, -ty)
        c, sn = np.cos(a), np.sin(a)
        A = np.array([[s * c, -s * sn, 0], [s * sn, s * c, 0], [1e-5 * t if moving else 0, 0, 1]])
        A = A @ np.array([[1, 0, -tx], [0, 1, -ty], [0, 0, 1.0]])
        Hs.append(A)
    frames = np.empty((T, h, w, 3), np.uint8)
    bgs = np.empty_like(frames)
    masks = np.zeros((T, h, w), bool)
    H_pair = np.empty((T, 3, 3))
    for t in range(T):
        bgs[t] = cv2.warpPerspective(tex, Hs[t], (w, h), flags=cv2.INTER_LINEAR)
        H_pair[t] = np.eye(3) if t == 0 else Hs[t] @ np.linalg.inv(Hs[t - 1])
        img = bgs[t].copy()
        m = np.zeros((h, w), np.uint8)
        cx = int(20 + (w - 40) * t / max(T - 1, 1))
        cv2.ellipse(m, (cx, h // 2), (8, 25), 0, 0, 360, 1, -1)
        masks[t] = m > 0
        img[masks[t]] = (40, 40, 200)
        frames[t] = img
    return frames, bgs, masks, H_pair
