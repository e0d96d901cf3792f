"""Per-part colour histograms (step 8 of DESIGN.md) and integer colour quantisation.

Colours are quantised once per frame to an integer bin index ``q = (c0 * b + c1) * b + c2`` over a
``b x b x b`` grid in either ``"bgr"`` (each channel 0..255) or ``"hsv"`` (OpenCV: hue 0..179,
saturation and value 0..255). The refiner then looks probabilities up by ``q`` without touching
colours again.

A part's histogram is learned from the pixels its (slightly shrunk) initial pose covers in the frames
of the detections, smoothed with a Gaussian over the bins (hue wraps around) and mixed with a
uniform floor so that no colour has zero probability.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from keypose_flow.lazy import cv2
import numpy as np

from ..params import param

__all__ = ["SPACES", "AppearanceSettings", "convert_colour", "channel_ranges", "quantise", "part_histograms",
           "histogram_from_pixels", "histogram_from_counts", "part_counts", "histograms_from_part_counts",
           "learn_appearance", "gaussian_smooth"]

SPACES = ("hsv", "bgr")


@dataclass
class AppearanceSettings:
    """Settings of the part histograms (the ``appearance/part_histograms`` stage's parameters)."""

    bins: int = param(8, "histogram bins per colour channel")
    space: str = param("hsv", "colour space of the histograms", choices=SPACES)
    smooth: float = param(0.7, "Gaussian smoothing over the bins (sigma, bins)")
    floor: float = param(0.02, "mass of the uniform distribution mixed in (no colour has zero probability)")
    shrink: float = param(0.8, "part radii multiplier when labelling pixels (keeps edges out)")
    around: int = param(1, "also use frames up to this far from each detection")


def channel_ranges(space: str) -> np.ndarray:
    """Number of levels per channel of a colour space, shape (3,): hsv (180, 256, 256), bgr 256s."""
    if space == "hsv":
        return np.array([180.0, 256.0, 256.0])
    if space == "bgr":
        return np.array([256.0, 256.0, 256.0])
    raise ValueError(f"colour space {space!r} is not known; use one of {SPACES}")


def convert_colour(images: np.ndarray, space: str) -> np.ndarray:
    """Convert uint8 BGR images (..., H, W, 3) to ``space`` (uint8, same shape)."""
    channel_ranges(space)
    images = np.asarray(images)
    if images.dtype != np.uint8 or images.shape[-1] != 3:
        raise ValueError(f"convert_colour: images must be uint8 (..., H, W, 3) BGR, got "
                         f"{images.dtype} {images.shape}")
    if space == "bgr":
        return images
    flat = images.reshape((-1,) + images.shape[-3:])
    out = np.stack([cv2.cvtColor(im, cv2.COLOR_BGR2HSV) for im in flat])
    return out.reshape(images.shape)


def quantise(images: np.ndarray, bins: int, space: str = AppearanceSettings.space) -> np.ndarray:
    """Integer colour bin of every pixel.

    Parameters
    ----------
    images : ndarray of shape (..., H, W, 3), uint8 BGR
    bins : int
        Bins per channel b (2..64).
    space : {"hsv", "bgr"}

    Returns
    -------
    q : ndarray of shape (..., H, W), int32
        ``(i0 * b + i1) * b + i2`` with ``i_c = floor(c * b / levels_c)``, in [0, b**3).
    """
    if not 2 <= int(bins) <= 64:
        raise ValueError(f"quantise: bins must lie in 2..64, got {bins}")
    b = int(bins)
    conv = convert_colour(images, space)
    t0, t1, t2 = _bin_tables(b, space)
    # the same integers as (i0 * b + i1) * b + i2 computed per pixel, from three 256-entry tables (~3x faster)
    return t0[conv[..., 0]] + t1[conv[..., 1]] + t2[conv[..., 2]]


@lru_cache(maxsize=16)
def _bin_tables(b: int, space: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per channel c, int32 tables (256,) of ``min(floor(v * b / levels_c), b - 1) * b**(2 - c)`` for
    every uint8 value v (what :func:`quantise` adds up per pixel; read-only)."""
    levels = channel_ranges(space).astype(np.int64)
    v = np.arange(256, dtype=np.int64)
    out = []
    for c in range(3):
        t = (np.minimum((v * b) // levels[c], b - 1) * b ** (2 - c)).astype(np.int32)
        t.setflags(write=False)
        out.append(t)
    return tuple(out)


def gaussian_smooth(h: np.ndarray, sigma: float, wrap_first: bool) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(h, sigma, mode=[wrap or nearest, nearest, nearest])`` of a float64
    array ``(b, b, b)``, bit for bit: the same kernel (truncated at 4 sigma) and, per axis, the same
    symmetric sum in the same order (the centre term, then the pairs from the farthest in).

    Written out because the refine stage's appearance fits were the first (often the only) users of
    ``scipy.ndimage`` in a ``--from refine`` run: its import alone cost ~0.6 s there. ``tests/refine/
    test_appearance_smoothing.py`` compares with scipy.
    """
    radius = int(4.0 * float(sigma) + 0.5)
    x = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (float(sigma) * float(sigma)) * x ** 2)     # scipy's _gaussian_kernel1d, order 0
    w = phi / phi.sum()
    out = np.asarray(h, float)
    for ax in range(out.ndim):
        pad = [(0, 0)] * out.ndim
        pad[ax] = (radius, radius)
        ext = np.pad(out, pad, mode="wrap" if (ax == 0 and wrap_first) else "edge")
        n = out.shape[ax]

        def at(k: int):
            return tuple(slice(radius + k, radius + k + n) if a == ax else slice(None) for a in range(out.ndim))
        acc = ext[at(0)] * w[radius]
        for j in range(radius, 0, -1):
            acc = acc + (ext[at(-j)] + ext[at(j)]) * w[radius - j]
        out = acc
    return out


def histogram_from_pixels(q: np.ndarray, bins: int, space: str = AppearanceSettings.space,
                          smooth: float = AppearanceSettings.smooth,
                          floor: float = AppearanceSettings.floor) -> np.ndarray:
    """Smoothed, floored colour histogram of quantised pixels.

    Parameters
    ----------
    q : ndarray of shape (N,) int
        Quantised colours (:func:`quantise`).
    bins : int
    space : {"hsv", "bgr"}
        Hue (first channel of hsv) wraps around when smoothing.
    smooth : float
        Gaussian sigma over the bins (0: no smoothing).
    floor : float
        Mass of the uniform distribution mixed in, in (0, 1): every bin gets >= floor / b**3.

    Returns
    -------
    hist : ndarray of shape (b, b, b) float64
        Probabilities summing to 1 (uniform when ``q`` is empty).
    """
    b = int(bins)
    return histogram_from_counts(np.bincount(np.asarray(q, np.int64).ravel(), minlength=b ** 3), bins, space,
                                 smooth, floor)


def histogram_from_counts(counts: np.ndarray, bins: int, space: str = AppearanceSettings.space,
                          smooth: float = AppearanceSettings.smooth,
                          floor: float = AppearanceSettings.floor) -> np.ndarray:
    """:func:`histogram_from_pixels` of the pixels whose bin counts are ``counts`` (b**3,) int (the same
    floats: counts added up over chunks of frames are exact integers)."""
    if not 0.0 < floor < 1.0:
        raise ValueError(f"histogram_from_pixels: floor must lie in (0, 1), got {floor}")
    b = int(bins)
    h = np.asarray(counts).astype(float).reshape(b, b, b)
    if h.sum() == 0:
        return np.full((b, b, b), 1.0 / b ** 3)
    if smooth > 0:
        h = gaussian_smooth(h, smooth, wrap_first=space == "hsv")
    h /= h.sum()
    return (1.0 - floor) * h + floor / b ** 3


def part_histograms(q: np.ndarray, labels: np.ndarray, n_parts: int, bins: int,
                    space: str = AppearanceSettings.space, smooth: float = AppearanceSettings.smooth,
                    floor: float = AppearanceSettings.floor) -> tuple[np.ndarray, np.ndarray]:
    """Colour histogram of every body part and of the background.

    Parameters
    ----------
    q : ndarray of shape (n, H, W) int
        Quantised frames (:func:`quantise`).
    labels : ndarray of shape (n, H, W) uint8
        Part labels of the same frames (0 = background, p + 1 = part p), e.g. rendered from the
        initial poses at the frames of the detections. Other values (e.g. 255 on a band around
        the body) count for neither.
    n_parts : int
        P.
    bins, space, smooth, floor
        See :func:`histogram_from_pixels`.

    Returns
    -------
    hist : ndarray of shape (P, b, b, b) float64
        Per-part probabilities. A part that covers no pixel (always hidden) gets the histogram of
        all body pixels.
    background_hist : ndarray of shape (b, b, b) float64
        Histogram of the pixels outside the body.
    """
    q = np.asarray(q)
    labels = np.asarray(labels)
    if q.shape != labels.shape:
        raise ValueError(f"part_histograms: q {q.shape} and labels {labels.shape} must have the same "
                         "shape (one label map per quantised frame)")
    lab = labels.ravel()
    qq = q.ravel()
    body_all = histogram_from_pixels(qq[lab > 0], bins, space, smooth, floor)
    hist = np.empty((n_parts,) + (int(bins),) * 3)
    for p in range(n_parts):
        sel = qq[lab == p + 1]
        hist[p] = histogram_from_pixels(sel, bins, space, smooth, floor) if len(sel) else body_all
    background = histogram_from_pixels(qq[lab == 0], bins, space, smooth, floor)
    return hist, background


def learn_appearance(frames: np.ndarray, joints: np.ndarray, valid: np.ndarray, cameras_of, detection_frames,
                     body, settings: AppearanceSettings | None = None) -> dict:
    """The ``appearance`` artefact: part histograms learned where the poses project around the detections.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    joints : ndarray of shape (T, B, 3)
        World joints of the initial poses, metres.
    valid : ndarray of shape (T,) bool
    cameras_of : callable
        ``frames (n,) int -> list of Camera`` of those frames.
    detection_frames : ndarray of shape (K,) int
        Frames of the retained detections.
    body : BodyModel
    settings : AppearanceSettings, optional

    Returns
    -------
    dict
        ``hist (P, b, b, b)``, ``bins``, ``space``, ``background_hist (b, b, b)``, ``part_names (P,)``,
        ``frames`` (those learned from).

    Raises
    ------
    ValueError
        When no frame around a detection has a valid pose.
    """
    s = settings if settings is not None else AppearanceSettings()
    T, H, W = frames.shape[:3]
    det = np.unique(np.asarray(detection_frames, np.int64))
    use = np.unique(np.clip((det[:, None] + np.arange(-s.around, s.around + 1)).ravel(), 0, T - 1))
    use = use[np.asarray(valid, bool)[use]]
    if len(use) == 0:
        raise ValueError("appearance/part_histograms: no detection frame has a valid initial pose; "
                         "connect the initializer's poses for this track")
    cams = cameras_of(use)
    counts = part_counts(frames, np.asarray(joints), use, cams, body, s)
    hist, bh = histograms_from_part_counts(counts, body.n_parts, s.bins, s.space, s.smooth, s.floor)
    return {"hist": hist, "bins": int(s.bins), "space": s.space, "background_hist": bh,
            "part_names": np.array(body.part_names), "frames": use}


#: frames labelled and quantised at a time by :func:`part_counts` (~1 MB of working buffers per frame
#: at 320x240: bounded however long the clip)
APPEARANCE_CHUNK = 32


def part_counts(frames, joints: np.ndarray, use: np.ndarray, cameras: list, body,
                settings: AppearanceSettings) -> np.ndarray:
    """Colour bin counts of each part, of all body pixels and of the background, over frames ``use``.

    The frames are read, labelled and quantised :data:`APPEARANCE_CHUNK` at a time (``frames`` may be
    lazy: only those frames are read).

    Parameters
    ----------
    frames : array of shape (T, H, W, 3) uint8 BGR
    joints : ndarray of shape (T, B, 3)
        World joints, metres.
    use : ndarray of shape (n,) int
        Frames learned from, increasing.
    cameras : list of Camera, length n
        The cameras of those frames.
    body : BodyModel
    settings : AppearanceSettings

    Returns
    -------
    ndarray of shape (P + 2, b**3) int64
        Rows 0..P-1 the parts (label p + 1), row P every body pixel (label 1..P), row P + 1 the
        background (label 0; pixels near the body, label 255, count for neither).
    """
    from .labels import label_frames
    s = settings
    H, W = frames.shape[1:3]
    P, nb = body.n_parts, int(s.bins) ** 3
    counts = np.zeros((P + 2, nb), np.int64)
    for a in range(0, len(use), APPEARANCE_CHUNK):
        idx = use[a:a + APPEARANCE_CHUNK]
        cams = cameras[a:a + APPEARANCE_CHUNK]
        J = joints[idx]
        labels = label_frames(J, body, cams, (H, W), s.shrink)
        # pixels near the body are neither part nor background (label 255 is ignored)
        near = label_frames(J, body, cams, (H, W), 1.0 / s.shrink) > 0
        labels[(labels == 0) & near] = 255
        q = quantise(frames[idx], s.bins, s.space)
        lab, qq = labels.ravel(), q.ravel()
        counts[P] += np.bincount(qq[lab > 0], minlength=nb)
        for p in range(P):
            counts[p] += np.bincount(qq[lab == p + 1], minlength=nb)
        counts[P + 1] += np.bincount(qq[lab == 0], minlength=nb)
    return counts


def histograms_from_part_counts(counts: np.ndarray, n_parts: int, bins: int,
                                space: str = AppearanceSettings.space, smooth: float = AppearanceSettings.smooth,
                                floor: float = AppearanceSettings.floor) -> tuple[np.ndarray, np.ndarray]:
    """:func:`part_histograms` from :func:`part_counts`' rows (the same floats, bit for bit)."""
    body_all = histogram_from_counts(counts[n_parts], bins, space, smooth, floor)
    hist = np.empty((n_parts,) + (int(bins),) * 3)
    for p in range(n_parts):
        hist[p] = histogram_from_counts(counts[p], bins, space, smooth, floor) if counts[p].sum() else body_all
    return hist, histogram_from_counts(counts[n_parts + 1], bins, space, smooth, floor)
