"""Key postures found automatically from the kinematics.

Walking — one key posture per gait cycle, ``"left_front"``: the legs are furthest apart with the left
leg in front. With ``f(t)`` the horizontal walking direction (the root's velocity smoothed over
``smooth`` seconds), the signed stride ``s(t) = (left ankle − right ankle) · f(t)`` is computed per
frame; key postures are its local maxima that exceed half of its largest value and lie at least
``min_gap`` seconds apart (more than half a cycle, so the right-front maxima in between — minima of
``s`` — never count).

Golf — three per swing, from the speed of the hands (mean of the ends of ``lhand`` and ``rhand``),
smoothed over 50 ms:

- ``impact`` (not a key posture, an anchor): the frame of largest hand speed;
- ``top`` (top of the backswing, upswing → downswing): the slowest frame of the hands (they stop and
  reverse there) among the frames from 1.5 s to 0.1 s before impact at which the hands are in the
  upper half of their rise;
- ``address`` (start, still): the last frame before the top at which the hands are still
  (speed below ``still_speed``) and low (within 10 cm of their lowest point before impact), i.e. the
  moment before the take-away;
- ``finish`` (end): the slowest frame of the hands between 0.25 s after impact and the end of the
  follow-through (1.5 s after impact or the end of the trial): the held pose after the swing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeleton import Skeleton

__all__ = ["KeyPoses", "walking_keyposes", "golf_keyposes", "find_keyposes", "signed_stride", "hand_speed",
           "KEY_NAMES"]

#: key posture names per activity, in phase order
KEY_NAMES = {"walking": ("left_front",), "golf": ("address", "top", "finish")}


@dataclass(frozen=True)
class KeyPoses:
    """Key postures of one trial.

    Attributes
    ----------
    names : tuple of str, length K
    frames : ndarray of shape (K,), int
        For walking, every left-front frame in time order (names repeat); for golf, one swing.
    """

    names: tuple[str, ...]
    frames: np.ndarray


def _walking_direction(joints: np.ndarray, fps: float, smooth: float) -> np.ndarray:
    v = np.gradient(joints[:, 0, :2], axis=0) * fps
    w = max(int(round(smooth * fps)), 1)
    from scipy.ndimage import uniform_filter1d   # lazy: scipy.ndimage is 0.3 s to import
    v = uniform_filter1d(v, size=w, axis=0, mode="nearest")
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)


def signed_stride(skeleton: Skeleton, joints: np.ndarray, fps: float, smooth: float = 1.0
                  ) -> np.ndarray:
    """``(left ankle − right ankle) · walking direction`` per frame (T,), metres."""
    f = _walking_direction(joints, fps, smooth)
    d = joints[:, skeleton.index("ltibia"), :2] - joints[:, skeleton.index("rtibia"), :2]
    return np.sum(d * f, axis=1)


def walking_keyposes(skeleton: Skeleton, joints: np.ndarray, fps: float, min_gap: float = 0.6,
                     smooth: float = 1.0) -> KeyPoses:
    """Left-front key postures of a walking trial (see the module docstring).

    Parameters
    ----------
    skeleton : Skeleton
    joints : ndarray of shape (T, B, 3)
    fps : float
    min_gap : float
        Smallest time between two key postures, seconds.
    smooth : float
        Window of the walking-direction smoothing, seconds.

    Returns
    -------
    KeyPoses
        ``names`` all ``"left_front"``; may be empty for a trial shorter than a step.
    """
    s = signed_stride(skeleton, joints, fps, smooth)
    if s.max() <= 0:
        return KeyPoses((), np.zeros(0, np.int64))
    from scipy.signal import find_peaks          # lazy: scipy.signal is 0.7 s to import
    peaks, _ = find_peaks(s, height=0.5 * s.max(), distance=max(int(min_gap * fps), 1))
    return KeyPoses(("left_front",) * len(peaks), peaks.astype(np.int64))


def hand_speed(skeleton: Skeleton, joints: np.ndarray, fps: float, smooth: float = 0.05) -> np.ndarray:
    """Speed (T,) of the midpoint of the two hands, m/s, smoothed over ``smooth`` seconds."""
    h = 0.5 * (joints[:, skeleton.index("lhand")] + joints[:, skeleton.index("rhand")])
    w = max(int(round(smooth * fps)), 1)
    from scipy.ndimage import uniform_filter1d
    h = uniform_filter1d(h, size=w, axis=0, mode="nearest")
    return np.linalg.norm(np.gradient(h, axis=0), axis=1) * fps


def golf_keyposes(skeleton: Skeleton, joints: np.ndarray, fps: float, still_speed: float = 0.10
                  ) -> KeyPoses:
    """Address, top of the backswing and finish of one golf swing (see the module docstring).

    Raises
    ------
    ValueError
        If the trial holds no swing (no still frame before the top, or too short).
    """
    v = hand_speed(skeleton, joints, fps)
    z = 0.5 * (joints[:, skeleton.index("lhand"), 2] + joints[:, skeleton.index("rhand"), 2])
    T = len(v)
    impact = int(np.argmax(v))
    lo, hi = max(impact - int(1.5 * fps), 0), impact - int(0.1 * fps)
    if hi <= lo + 1:
        raise ValueError("golf_keyposes: the fastest hand motion is at the very start of the trial; "
                         "is this a golf swing from address?")
    z_low, z_high = z[:hi].min(), z[lo:hi].max()
    upper = np.flatnonzero(z[lo:hi] > z_low + 0.5 * (z_high - z_low)) + lo
    if len(upper) == 0:
        raise ValueError("golf_keyposes: the hands never rise before impact; not a golf swing")
    top = int(upper[np.argmin(v[upper])])
    still = np.flatnonzero((v[:top] < still_speed) & (z[:top] < z_low + 0.1))
    if len(still) == 0:
        raise ValueError("golf_keyposes: the hands are never still before the top of the backswing; "
                         f"raise still_speed (now {still_speed} m/s) or trim the trial")
    address = int(still[-1])
    a, b = impact + int(0.25 * fps), min(impact + int(1.5 * fps), T)
    if b - a < 2:
        raise ValueError("golf_keyposes: the trial ends before the follow-through")
    finish = a + int(np.argmin(v[a:b]))
    return KeyPoses(KEY_NAMES["golf"], np.array([address, top, finish], np.int64))


def find_keyposes(activity: str, skeleton: Skeleton, joints: np.ndarray, fps: float) -> KeyPoses:
    """Key postures for ``activity`` in ``("walking", "golf")``."""
    if activity == "walking":
        return walking_keyposes(skeleton, joints, fps)
    if activity == "golf":
        return golf_keyposes(skeleton, joints, fps)
    raise ValueError(f"find_keyposes: unknown activity {activity!r}; known: walking, golf")
