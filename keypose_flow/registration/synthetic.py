"""Planar test sequences with known ground homographies (a fixture for registration, not a scene).

A textured ground (z = 0) and a textured wall (the plane Y = ``wall_y``) are seen by a pinhole camera
that pans and translates to follow a walker; the walker is a textured billboard (an occluder whose
features move with the person, not with the ground). Frames get blur and noise. Ground truth: the
per-frame ``H_ground``, the walker's ground positions and boxes.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at

__all__ = ["PlanarSequence", "planar_sequence", "walker_path"]


@dataclass
class PlanarSequence:
    """A rendered planar sequence.

    Attributes
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    K : ndarray of shape (3, 3)
    H_ground : ndarray of shape (T, 3, 3)
        True ground -> pixels.
    R : ndarray of shape (T, 3, 3)
    t : ndarray of shape (T, 3)
    walker_xy : ndarray of shape (T, 2), metres
    boxes : list of ndarray (1, 4)
        Walker box per frame ``(u0, v0, u1, v1)``, pixels.
    fps : float
    """

    frames: np.ndarray
    K: np.ndarray
    H_ground: np.ndarray
    R: np.ndarray
    t: np.ndarray
    walker_xy: np.ndarray
    boxes: list
    fps: float

    def hypotheses(self) -> dict:
        """The walker as one detector-like hypothesis per frame (u, v, height_px, score)."""
        b = np.concatenate(self.boxes)
        return {"frame": np.arange(len(b)), "u": 0.5 * (b[:, 0] + b[:, 2]), "v": b[:, 3],
                "height_px": b[:, 3] - b[:, 1], "score": np.ones(len(b))}


def walker_path(kind: str, n_frames: int, fps: float = 25.0, speed: float = 1.4,
                radius: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """Ground positions (T, 2) metres and headings (T,) radians of a straight or circular walk."""
    s = speed * np.arange(n_frames) / fps
    if kind == "straight":
        return np.stack([s, np.zeros_like(s)], 1), np.zeros_like(s)
    if kind == "circle":
        a = s / radius - np.pi / 2
        xy = np.stack([radius * np.cos(a), radius * np.sin(a) + radius], 1)
        return xy, np.mod(a + np.pi / 2 + np.pi, 2 * np.pi) - np.pi
    raise ValueError(f"walker_path: kind must be 'straight' or 'circle', got {kind!r}")


def _texture(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Multi-scale blotches plus a few tile lines: corners at many scales."""
    img = np.zeros((h, w, 3), np.float32)
    for cell, amp in ((64, 60.0), (16, 45.0), (4, 35.0), (1, 20.0)):
        small = rng.uniform(-1, 1, ((h + cell - 1) // cell + 1, (w + cell - 1) // cell + 1, 3)).astype(np.float32)
        big = cv2.resize(small, (small.shape[1] * cell, small.shape[0] * cell), interpolation=cv2.INTER_CUBIC)
        img += amp * big[:h, :w]
    img += 128.0
    img[::100, :, :] *= 0.5
    img[:, ::100, :] *= 0.5
    return np.clip(img, 0, 255).astype(np.uint8)


def _warp_mipmapped(pyramid: list, M: np.ndarray, size: tuple[int, int], C: np.ndarray, d: np.ndarray,
                    lam: np.ndarray, focal_px: float, res: float) -> np.ndarray:
    """Warp a texture pyramid (level l has pixels of res * 2^l metres) with per-pixel level blending.

    The ground footprint of a pixel is depth / (f |cos incidence|) along the ray; the level is
    log2(footprint / res), blended linearly between the two nearest levels (no aliasing far away).
    """
    W, Hh = size
    with np.errstate(divide="ignore", invalid="ignore"):
        foot = np.abs(lam) / focal_px / np.maximum(np.abs(d[:, 2]), 1e-3)
        level = np.clip(np.log2(np.maximum(foot / res, 1e-6)), 0, len(pyramid) - 1).reshape(Hh, W)
    out = np.zeros((Hh, W, 3), np.float32)
    wsum = np.zeros((Hh, W, 1), np.float32)
    for l, tex in enumerate(pyramid):
        w = np.clip(1.0 - np.abs(level - l), 0, 1).astype(np.float32)[..., None]
        if not np.any(w > 0):
            continue
        S = np.diag([2.0 ** -l, 2.0 ** -l, 1.0])
        # pyrDown: pixel i of level l is centred on pixel 2^l i of level 0 (no offset)
        Ml = M @ np.linalg.inv(S)
        img = cv2.warpPerspective(tex, Ml, (W, Hh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        out += w * img
        wsum += w
    return np.clip(out / np.maximum(wsum, 1e-6), 0, 255).astype(np.uint8)


def planar_sequence(n_frames: int = 300, kind: str = "straight", size: tuple[int, int] = (640, 480),
                    focal_px: float = 700.0, fps: float = 25.0, rng: np.random.Generator | int = 0,
                    noise: float = 3.0, wall_y: float = 14.0, cam_height: float = 2.0,
                    cam_distance: float = 7.0, texture_res: float = 0.02) -> PlanarSequence:
    """Render a panning and translating camera following a walker over a textured ground.

    Parameters
    ----------
    n_frames : int
    kind : {"straight", "circle"}
        The walker's path (see :func:`walker_path`).
    size : (width, height), pixels
    focal_px : float
    fps : float
    rng : numpy.random.Generator or int
    noise : float
        Standard deviation of the additive Gaussian pixel noise (grey levels).
    wall_y : float
        The wall plane Y = wall_y, metres (features there are off the ground plane).
    cam_height, cam_distance : float
        Camera height above the ground and its lateral distance from the walker's path, metres.
    texture_res : float
        Ground and wall texture resolution, metres per texel (coarser renders faster).
    """
    rng = np.random.default_rng(rng)
    W, Hh = size
    K = intrinsics(focal_px, W, Hh)
    xy, _ = walker_path(kind, n_frames, fps)
    res = float(texture_res)  # metres per texture pixel
    x0, y0 = xy[:, 0].min() - 25.0, -25.0
    x1, y1 = xy[:, 0].max() + 25.0, wall_y + 1.0
    gtex = _texture(rng, int((y1 - y0) / res), int((x1 - x0) / res))
    A_g = np.array([[1 / res, 0, -x0 / res], [0, 1 / res, -y0 / res], [0, 0, 1]])  # ground -> texture px
    pyramid = [gtex]
    for _ in range(4):
        pyramid.append(cv2.pyrDown(pyramid[-1]))
    wtex = _texture(rng, int(8.0 / res), int((x1 - x0) / res))
    A_w = np.array([[1 / res, 0, -x0 / res], [0, -1 / res, 8.0 / res], [0, 0, 1]])  # wall (X, Z) -> px
    ptex = _texture(rng, 180, 60)
    ptex = cv2.addWeighted(ptex, 0.5, np.full_like(ptex, (40, 60, 160)), 0.5, 0)

    uu, vv = np.meshgrid(np.arange(W, dtype=float), np.arange(Hh, dtype=float))
    pix = np.stack([uu.ravel(), vv.ravel()], 1)
    frames = np.zeros((n_frames, Hh, W, 3), np.uint8)
    Rs = np.zeros((n_frames, 3, 3)); ts = np.zeros((n_frames, 3)); Hg = np.zeros((n_frames, 3, 3))
    boxes = []
    t_s = np.arange(n_frames) / fps
    for i in range(n_frames):
        wx, wy = xy[i]
        if kind == "straight":
            eye = np.array([0.6 * wx - 2.0, wy - cam_distance, cam_height + 0.1 * np.sin(0.7 * t_s[i])])
        else:
            eye = np.array([0.3 * wx, 0.3 * wy - cam_distance, cam_height + 0.1 * np.sin(0.7 * t_s[i])])
        target = np.array([wx, wy, 0.5])
        R, t = look_at(eye, target)
        Rs[i], ts[i] = R, t
        H = ground_homography(K, R, t)
        Hg[i] = H / H[2, 2]
        Hw = K @ np.stack([R[:, 0], R[:, 2], R[:, 1] * wall_y + t], 1)  # wall (X, Z, 1) -> pixels
        wall = cv2.warpPerspective(wtex, Hw @ np.linalg.inv(A_w), (W, Hh), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REFLECT)
        # ground visible where the pixel's ray hits z = 0 in front of the camera and before the wall
        d = np.concatenate([pix, np.ones((len(pix), 1))], 1) @ np.linalg.inv(K).T @ R  # world rays
        C = -R.T @ t
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = -C[2] / d[:, 2]
        gy = C[1] + lam * d[:, 1]
        on_ground = ((lam > 0) & (gy < wall_y)).reshape(Hh, W)
        ground = _warp_mipmapped(pyramid, Hg[i] @ np.linalg.inv(A_g), (W, Hh), C, d, lam, focal_px, res)
        img = np.where(on_ground[..., None], ground, wall)
        # the walker: a billboard 1.75 m tall, 0.55 m wide, facing the camera
        foot = apply_homography(Hg[i], xy[i:i + 1])[0]
        top_cam = R @ np.array([wx, wy, 1.75]) + t
        top = (K @ top_cam)[:2] / (K @ top_cam)[2]
        hpx = max(foot[1] - top[1], 4.0)
        wpx = hpx * 0.55 / 1.75
        box = np.array([foot[0] - wpx / 2, top[1], foot[0] + wpx / 2, foot[1]])
        boxes.append(box[None])
        a, b = int(round(box[0])), int(round(box[2]))
        c, e = int(round(box[1])), int(round(box[3]))
        a2, b2, c2, e2 = max(a, 0), min(b, W), max(c, 0), min(e, Hh)
        if a2 < b2 and c2 < e2:
            phase = int(10 * t_s[i]) % 2  # the person's appearance changes (limbs move)
            pt = cv2.resize(np.roll(ptex, 7 * phase, axis=0), (b - a, e - c))
            img[c2:e2, a2:b2] = pt[c2 - c:e2 - c, a2 - a:b2 - a]
        img = cv2.GaussianBlur(img, (0, 0), 0.7)
        if noise > 0:
            img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
        frames[i] = img
    return PlanarSequence(frames=frames, K=K, H_ground=Hg, R=Rs, t=ts, walker_xy=xy, boxes=boxes, fps=fps)
