"""Procedural textures (BGR uint8) for the synthetic world: paving, walls, crates, posters, clothing.

Every function takes a ``numpy.random.Generator``; the same generator state gives the same bytes.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["value_noise", "paving", "brick", "plaster", "crate", "poster", "skyline_panorama",
           "clothing", "WALL_STYLES"]

WALL_STYLES = ("brick", "plaster", "crate", "poster")


def value_noise(h: int, w: int, cell: float, rng: np.random.Generator, octaves: int = 3
                ) -> np.ndarray:
    """Smooth multi-octave value noise in [-1, 1], shape (h, w), float32.

    ``cell`` is the size of the coarsest noise cell in pixels; each octave halves it.
    """
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for _ in range(octaves):
        gh, gw = max(2, int(np.ceil(h / cell)) + 1), max(2, int(np.ceil(w / cell)) + 1)
        g = rng.uniform(-1, 1, (gh, gw)).astype(np.float32)
        up = cv2.resize(g, (int(round((gw - 1) * cell)) + 1, int(round((gh - 1) * cell)) + 1),
                        interpolation=cv2.INTER_CUBIC)
        out += amp * up[:h, :w]
        total += amp
        amp *= 0.5
        cell = max(cell / 2.0, 1.0)
    return np.clip(out / total, -1, 1)


def _to_u8(x: np.ndarray) -> np.ndarray:
    return np.clip(x + 0.5, 0, 255).astype(np.uint8)


def paving(h: int, w: int, res: float, rng: np.random.Generator) -> np.ndarray:
    """Paved ground: slabs in running bond with per-slab colour, grout, grain, stains and pebbles.

    Parameters
    ----------
    h, w : int
        Texture size, pixels.
    res : float
        Metres per pixel (slabs are 0.4-0.8 m, so the pattern keeps its scale).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray of shape (h, w, 3), uint8 BGR
    """
    slab_w = rng.uniform(0.5, 0.8) / res
    slab_h = slab_w * rng.uniform(0.5, 0.8)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    row = np.floor(yy / slab_h).astype(np.int64)
    offs = rng.uniform(0, 1, row.max() + 2).astype(np.float32)
    xs = xx / slab_w + offs[row]
    col = np.floor(xs).astype(np.int64)
    fx = xs - col
    fy = yy / slab_h - row
    base = np.array(rng.uniform([90, 100, 110], [140, 150, 160]), np.float32)
    nid = (row * 7919 + col * 104729) % 65521
    table = rng.uniform(-1, 1, (65521, 3)).astype(np.float32)
    tint = table[nid]
    img = base + 28.0 * tint[..., :1] + 8.0 * tint
    grain = value_noise(h, w, 3.0, rng, octaves=2)
    img += 22.0 * grain[..., None]
    large = value_noise(h, w, 2.5 / res, rng, octaves=3)
    img *= (1.0 + 0.18 * large)[..., None]
    g = 0.03 / res / np.array([slab_w, slab_h])
    grout = (fx < g[0]) | (fx > 1 - g[0]) | (fy < g[1]) | (fy > 1 - g[1])
    img[grout] *= 0.55
    # pebbles and stains: thresholded fine noise, darker and lighter specks
    speck = value_noise(h, w, max(0.03 / res, 1.5), rng, octaves=1)
    img[speck > 0.55] *= 0.6
    img[speck < -0.6] *= 1.3
    stain = value_noise(h, w, 0.4 / res, rng, octaves=2)
    img[stain > 0.45] *= 0.75
    return _to_u8(img)


def brick(h: int, w: int, rng: np.random.Generator, px_per_m: float) -> np.ndarray:
    """Brick wall texture, shape (h, w, 3) uint8; bricks 0.22 x 0.07 m at ``px_per_m``."""
    bw, bh = 0.23 * px_per_m, 0.075 * px_per_m
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    row = np.floor(yy / bh).astype(np.int64)
    xs = xx / bw + 0.5 * (row % 2)
    col = np.floor(xs).astype(np.int64)
    fx, fy = xs - col, yy / bh - row
    base = np.array(rng.uniform([40, 60, 120], [70, 90, 170]), np.float32)
    nid = (row * 7919 + col * 104729) % 4099
    tint = rng.uniform(-1, 1, (4099, 3)).astype(np.float32)[nid]
    img = base + 25 * tint[..., :1] + 10 * tint
    img += 15 * value_noise(h, w, 2.0, rng, 2)[..., None]
    mortar = (fx < 0.06) | (fy < 0.12)
    img[mortar] = np.array([170, 175, 180], np.float32) + 10 * tint[mortar]
    img *= (1 + 0.15 * value_noise(h, w, 0.8 * px_per_m, rng, 2))[..., None]
    return _to_u8(img)


def plaster(h: int, w: int, rng: np.random.Generator, px_per_m: float) -> np.ndarray:
    """Painted plaster with panel seams, stains and a few drawn marks."""
    base = np.array(rng.uniform([80, 80, 80], [210, 210, 210]), np.float32)
    img = np.broadcast_to(base, (h, w, 3)).copy()
    img *= (1 + 0.12 * value_noise(h, w, 0.6 * px_per_m, rng, 3))[..., None]
    img += 12 * value_noise(h, w, 2.0, rng, 2)[..., None]
    step = int(rng.uniform(0.9, 1.5) * px_per_m)
    img[:, ::max(step, 4)] *= 0.6
    for _ in range(int(w * h / (px_per_m ** 2) * 2) + 3):
        c = tuple(float(x) for x in rng.uniform(0, 255, 3))
        p0 = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
        p1 = (p0[0] + int(rng.uniform(-0.5, 0.5) * px_per_m), p0[1] + int(rng.uniform(-0.3, 0.3) * px_per_m))
        cv2.line(img, p0, p1, c, max(1, int(0.02 * px_per_m)), cv2.LINE_AA)
    return _to_u8(img)


def crate(h: int, w: int, rng: np.random.Generator, px_per_m: float) -> np.ndarray:
    """Wooden crate face: planks with grain and a darker frame."""
    base = np.array(rng.uniform([40, 80, 110], [80, 130, 170]), np.float32)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    plank = np.floor(yy / (0.12 * px_per_m)).astype(int)
    tint = rng.uniform(-1, 1, plank.max() + 1).astype(np.float32)[plank]
    grain = value_noise(h, w, 1.0, rng, 2)
    streak = np.sin(xx / max(w, 1) * rng.uniform(20, 40) + 6 * value_noise(h, w, 0.3 * px_per_m, rng, 2))
    img = base * (1 + 0.15 * tint + 0.08 * streak)[..., None] + 10 * grain[..., None]
    edge = int(0.06 * px_per_m) + 1
    frame = np.zeros((h, w), bool)
    frame[:edge], frame[-edge:], frame[:, :edge], frame[:, -edge:] = True, True, True, True
    img[frame] *= 0.6
    img[(yy % (0.12 * px_per_m)) < 1.0] *= 0.7
    return _to_u8(img)


def poster(h: int, w: int, rng: np.random.Generator, px_per_m: float) -> np.ndarray:
    """Billboard: a background colour with random rectangles, discs and stripes (strong texture)."""
    img = np.empty((h, w, 3), np.float32)
    img[:] = rng.uniform(30, 230, 3)
    for _ in range(int(rng.integers(8, 20))):
        c = tuple(float(x) for x in rng.uniform(0, 255, 3))
        x0, y0 = int(rng.uniform(0, w)), int(rng.uniform(0, h))
        s = int(rng.uniform(0.1, 0.6) * px_per_m) + 2
        if rng.uniform() < 0.5:
            cv2.rectangle(img, (x0, y0), (x0 + s, y0 + int(s * rng.uniform(0.3, 1.5))), c, -1)
        else:
            cv2.circle(img, (x0, y0), s // 2, c, -1, cv2.LINE_AA)
    img += 10 * value_noise(h, w, 2.0, rng, 2)[..., None]
    return _to_u8(img)


def skyline_panorama(h: int, w: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Distant skyline (buildings, trees) as a panorama over azimuth.

    Returns
    -------
    texture : ndarray of shape (h, w, 3), uint8
        Rows span elevation from the skyline top (row 0) to the horizon (row h - 1).
    top : ndarray of shape (w,), float
        Height of the skyline at each azimuth column, as a fraction of the texture height (0..1).
    """
    top = np.zeros(w)
    x = 0
    while x < w:
        span = int(rng.uniform(0.01, 0.05) * w) + 1
        kind = rng.uniform()
        if kind < 0.5:
            top[x:x + span] = rng.uniform(0.3, 1.0)
        else:  # trees: bumpy
            t = np.arange(min(span, w - x))
            top[x:x + span] = rng.uniform(0.2, 0.6) + 0.1 * np.sin(t / max(span, 1) * np.pi * rng.integers(1, 4))
        x += span
    top = np.clip(top, 0.05, 1.0)
    img = np.empty((h, w, 3), np.float32)
    img[:] = np.array([95, 105, 100], np.float32)
    n = value_noise(h, w, 6.0, rng, 3)
    img *= (1 + 0.35 * n)[..., None]
    yy, xx = np.mgrid[0:h, 0:w]
    windows = ((yy // 3) % 2 == 0) & ((xx // 3) % 3 == 0) & (n > 0.1)
    img[windows] *= 1.4
    return _to_u8(img), top


def clothing(h: int, w: int, base_bgr: np.ndarray, pattern: str, rng: np.random.Generator
             ) -> np.ndarray:
    """A garment texture around a limb: rows along the limb, columns around it.

    Parameters
    ----------
    h, w : int
        Texture size (rows along the axis, columns around it).
    base_bgr : array_like of shape (3,)
        Main colour, BGR 0-255.
    pattern : {"plain", "stripes", "checks", "noise"}
    rng : numpy.random.Generator

    Returns
    -------
    ndarray of shape (h, w, 3), uint8
    """
    base = np.asarray(base_bgr, np.float32)
    img = np.broadcast_to(base, (h, w, 3)).copy()
    yy, xx = np.mgrid[0:h, 0:w]
    if pattern == "stripes":
        period = int(rng.integers(4, 9))
        alt = np.asarray(rng.uniform(0, 255, 3), np.float32)
        img[(yy // period) % 2 == 1] = 0.5 * base + 0.5 * alt
    elif pattern == "checks":
        p = int(rng.integers(4, 8))
        alt = base * np.float32(rng.uniform(0.5, 0.75))
        img[((yy // p) + (xx // p)) % 2 == 1] = alt
    elif pattern != "plain" and pattern != "noise":
        raise ValueError(f"clothing: unknown pattern {pattern!r}")
    img *= (1 + 0.12 * value_noise(h, w, 4.0, rng, 2))[..., None]
    if pattern == "noise":
        img *= (1 + 0.25 * value_noise(h, w, 2.0, rng, 2))[..., None]
    return _to_u8(img)
