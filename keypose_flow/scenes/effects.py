"""Image degradations of synthetic frames, each with a severity knob in [0, 1] (0 = off).

All functions take and return ``(H, W, 3) uint8`` BGR images and are deterministic given their
``numpy.random.Generator``.

=========  ==============================================================================
effect     severity 1 means
=========  ==============================================================================
noise      Gaussian read noise of 8 grey levels plus signal-dependent shot noise
           (standard deviation ``0.6 * sqrt(I)``; about 9.6 grey levels at I = 255)
blur       Gaussian defocus of 1.5 px standard deviation, plus a motion-blur streak of
           ``motion_px`` pixels along the image motion when given
jpeg       JPEG quality 20 (quality falls linearly from 95 at severity 0+)
=========  ==============================================================================
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["Effects", "add_noise", "blur", "jpeg", "apply_effects"]


@dataclass(frozen=True)
class Effects:
    """Severities of the image effects, each in [0, 1] (0 = off)."""

    noise: float = 0.3
    blur: float = 0.3
    jpeg: float = 0.3

    def __post_init__(self):
        for k in ("noise", "blur", "jpeg"):
            v = getattr(self, k)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"Effects.{k} must lie in [0, 1], got {v}")


# 256 quantiles of the standard normal: a random byte through this table is a (quantised)
# N(0, 1) sample, much cheaper than Box-Muller over a whole frame
_NORMAL_Q = None


def _normal_table() -> np.ndarray:
    global _NORMAL_Q
    if _NORMAL_Q is None:
        from scipy.special import ndtri
        _NORMAL_Q = ndtri((np.arange(256) + 0.5) / 256.0).astype(np.float32)
    return _NORMAL_Q


def add_noise(img: np.ndarray, severity: float, rng: np.random.Generator) -> np.ndarray:
    """Sensor noise: read noise plus shot noise (see the module table).

    The Gaussian samples are 256-level quantiles of N(0, 1) indexed by random bytes.
    """
    if severity <= 0:
        return img
    sig = (severity * (8.0 + 0.6 * np.sqrt(np.arange(256)))).astype(np.float32)
    n = _normal_table()[np.frombuffer(rng.bytes(img.size), np.uint8).reshape(img.shape)]
    out = img.astype(np.float32)
    out += sig[img] * n
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def _motion_kernel(length: float, angle: float) -> np.ndarray:
    n = int(np.ceil(length)) | 1
    k = np.zeros((n, n), np.float32)
    c = (n - 1) / 2.0
    d = np.array([np.cos(angle), np.sin(angle)])
    for s in np.linspace(-length / 2, length / 2, 4 * n):
        x, y = c + s * d
        k[int(round(y)), int(round(x))] += 1.0
    return k / k.sum()


def blur(img: np.ndarray, severity: float, motion_px: float = 0.0, motion_angle: float = 0.0
         ) -> np.ndarray:
    """Defocus (Gaussian, sigma ``1.5 * severity`` px) and an optional motion streak.

    Parameters
    ----------
    img : ndarray of shape (H, W, 3), uint8
    severity : float
    motion_px : float
        Length of the motion-blur streak in pixels (e.g. the image motion during the exposure).
    motion_angle : float
        Direction of the streak in the image, radians from +u towards +v.
    """
    out = img
    if severity > 0:
        out = cv2.GaussianBlur(out, (0, 0), sigmaX=1.5 * severity, borderType=cv2.BORDER_REFLECT)
    if motion_px >= 1.5:
        out = cv2.filter2D(out, -1, _motion_kernel(motion_px, motion_angle),
                           borderType=cv2.BORDER_REFLECT)
    return out


def jpeg(img: np.ndarray, severity: float) -> np.ndarray:
    """JPEG round trip at quality ``95 - 75 * severity`` (rounded)."""
    if severity <= 0:
        return img
    q = int(round(95 - 75 * severity))
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, q])
    if not ok:
        raise RuntimeError("effects.jpeg: OpenCV could not encode the image")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)


def apply_effects(img: np.ndarray, effects: Effects, rng: np.random.Generator,
                  motion_px: float = 0.0, motion_angle: float = 0.0) -> np.ndarray:
    """Blur, then noise, then JPEG (the order of a camera pipeline)."""
    out = blur(img, effects.blur, motion_px, motion_angle)
    out = add_noise(out, effects.noise, rng)
    return jpeg(out, effects.jpeg)
