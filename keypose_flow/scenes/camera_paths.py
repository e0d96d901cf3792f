"""Camera motions of synthetic scenes: static, panning, translating to follow the walker, hand-held.

All cameras share one intrinsic matrix (known focal length, principal point at the centre). The focal
length is chosen so that a person of ``body_height`` metres at the mean viewing distance is
``person_px`` pixels tall.

=========  ============================================================================================
mode       motion
=========  ============================================================================================
static     fixed camera looking at the centre of the person's track
pan        fixed position, turns to keep the (smoothed) person in view
follow     travels beside the person at ``distance`` (a tracking shot), looking at the person
handheld   ``follow`` plus a hand-held wobble (``wobble`` defaults to 0.6 in this mode)
orbit      ``follow`` whose azimuth turns at ``orbit_rate`` (default 0.35 rad/s, 20 deg/s): the camera
           circles the walker while travelling with it, so the view of the body sweeps through the
           clip (starting at ``azimuth``)
=========  ============================================================================================

Any mode takes ``wobble`` in [0, 1]: small band-limited rotations (1.5 deg at 1) and translations
(3 cm at 1) with a correlation time of about 0.3 s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import intrinsics, look_at
from ..mocap.rotations import rotvec_to_matrix
from .signals import smooth, smooth_noise

__all__ = ["CameraTrack", "camera_track", "CAMERA_MODES", "ORBIT_RATE"]

CAMERA_MODES = ("static", "pan", "follow", "handheld", "orbit")

#: azimuth rate of the ``orbit`` mode when none is given, rad/s
ORBIT_RATE = 0.35


@dataclass
class CameraTrack:
    """Per-frame cameras.

    Attributes
    ----------
    K : ndarray of shape (3, 3)
    R : ndarray of shape (T, 3, 3)
    t : ndarray of shape (T, 3)
    width, height : int
    static : bool
        True when every frame has the same R and t.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int
    static: bool

    @property
    def centers(self) -> np.ndarray:
        """Camera centres (T, 3), world metres."""
        return -np.einsum("tji,tj->ti", self.R, self.t)


def camera_track(target: np.ndarray, mode: str, width: int = 320, height: int = 240,
                 person_px: float = 90.0, body_height: float = 1.75, distance: float = 8.0,
                 cam_height: float = 2.2, azimuth: float = -np.pi / 2, wobble: float | None = None,
                 fps: float = 25.0, rng: np.random.Generator | None = None,
                 look_height: float = 0.9, orbit_rate: float | None = None) -> CameraTrack:
    """Cameras for every frame.

    Parameters
    ----------
    target : ndarray of shape (T, 3)
        The person's root position per frame, world metres.
    mode : {"static", "pan", "follow", "handheld", "orbit"}
    width, height : int
        Image size, pixels.
    person_px : float
        Wanted height of the person in pixels at the mean viewing distance.
    body_height : float
        The person's standing height, metres.
    distance : float
        Horizontal distance from the camera to the person (follow, handheld) or to the centre of
        the track (static, pan), metres. Static and pan cameras move back if needed so that the
        person never comes closer than ``0.7 * distance`` and the farthest point of the track is at
        most 1.7 times as far as the nearest.
    cam_height : float
        Camera height above the ground, metres.
    azimuth : float
        Direction, from the person (or the track centre), in which the camera stands. For ``follow``
        it is relative to the direction of travel (``-pi/2``: on the walker's right); ``0`` puts a
        moving camera ahead of the walker (walking towards it), ``pi`` behind.
    wobble : float, optional
        Hand-held wobble severity in [0, 1]; default 0.6 for ``handheld``, else 0.
    fps : float
        Frame rate (sets the wobble's time scale), frames/s.
    rng : numpy.random.Generator
        Needed when ``wobble > 0``.
    look_height : float
        Height of the point looked at, metres.
    orbit_rate : float, optional
        ``orbit`` only: azimuth change per second, rad/s (positive: counter-clockwise seen from
        above); default :data:`ORBIT_RATE`. Other modes ignore it.

    Returns
    -------
    CameraTrack
    """
    if mode not in CAMERA_MODES:
        raise ValueError(f"camera_track: unknown mode {mode!r}; choose one of {CAMERA_MODES}")
    target = np.asarray(target, float)
    T = len(target)
    if wobble is None:
        wobble = 0.6 if mode == "handheld" else 0.0
    if not 0 <= wobble <= 1:
        raise ValueError(f"camera_track: wobble must lie in [0, 1], got {wobble}")
    xy = target[:, :2]
    sm = smooth(xy, fps * 0.8)               # the walker's smoothed track (no bob, no sway)
    look = np.concatenate([sm, np.full((T, 1), look_height)], axis=1)
    if mode in ("static", "pan"):
        centre = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
        dirv = np.array([np.cos(azimuth), np.sin(azimuth)])
        # move back until the track keeps at least 0.7 * distance from the camera and the person's
        # size varies by at most 1.7 : 1 (so 90 px at the mean distance stays within 60-120 px)
        dist = distance
        for _ in range(400):
            eye_xy = centre + dist * dirv
            d = np.linalg.norm(xy - eye_xy, axis=1)
            if d.min() >= 0.7 * distance and d.max() <= 1.7 * d.min():
                break
            dist += 0.25
        eye = np.array([eye_xy[0], eye_xy[1], cam_height])
        eyes = np.repeat(eye[None], T, axis=0)
        if mode == "static":
            look = np.repeat(np.array([centre[0], centre[1], look_height])[None], T, axis=0)
    else:
        vel = np.gradient(sm, axis=0)
        spd = np.linalg.norm(vel, axis=1)
        heading = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
        if spd.max() < 1e-4:
            heading = np.zeros(T)
        heading = smooth(heading, fps * 1.0)
        a = heading + azimuth
        if mode == "orbit":
            rate = ORBIT_RATE if orbit_rate is None or not np.isfinite(orbit_rate) else float(orbit_rate)
            a = a + rate * np.arange(T) / fps
        eyes = np.stack([sm[:, 0] + distance * np.cos(a), sm[:, 1] + distance * np.sin(a),
                         np.full(T, cam_height)], axis=1)
    dists = np.linalg.norm(eyes[:, :2] - xy, axis=1)
    # focal length from the mean depth of the person (pinhole: h_px = f * h / z)
    f = person_px * float(np.mean(np.sqrt(dists ** 2 + (cam_height - look_height) ** 2))) / body_height
    K = intrinsics(f, width, height)
    R = np.empty((T, 3, 3))
    t = np.empty((T, 3))
    if wobble > 0:
        if rng is None:
            raise ValueError("camera_track: wobble > 0 needs an rng (numpy Generator)")
        corr = 0.3 * fps
        rot = smooth_noise(T, 3, corr, rng) * np.deg2rad(1.5) * wobble
        trans = smooth_noise(T, 3, corr, rng) * 0.03 * wobble
        eyes = eyes + trans
    for i in range(T):
        Ri, ti = look_at(eyes[i], look[i])
        if wobble > 0:
            Rw = rotvec_to_matrix(rot[i])
            Ri = Rw @ Ri
            ti = -Ri @ eyes[i]
        R[i], t[i] = Ri, ti
    static = mode == "static" and wobble == 0
    return CameraTrack(K, R, t, width, height, static)
