"""Ground paths and the motion edits of synthetic walks: resampling, looping gait cycles, bending.

A ground path is a curve on z = 0 parametrised by arc length s (metres), defined by its curvature
kappa(s): straight (0), circle of radius R (1 / R), S-curve (``kappa_max * sin(2 pi s / wavelength)``).
Positions and headings are integrated once on a 1 cm grid and interpolated.

Motion arrays follow ``keypose_flow.mocap``: joints ``(T, B, 3)`` world metres (bone ends, index 0 the
root), the root's world rotation ``(T, 3, 3)``, headings ``(T,)`` radians about +z.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mocap.rotations import (matrix_to_quat, quat_slerp, quat_to_matrix, quat_to_rotvec,
                               rot_z, rotvec_to_quat)
from .signals import smooth

__all__ = ["GroundPath", "make_path", "resample_motion", "find_loop", "loop_motion", "LoopedMotion",
           "bend_to_path", "rigid_place", "root_rotvec", "PATH_KINDS"]

PATH_KINDS = ("straight", "circle", "s_curve")


@dataclass
class GroundPath:
    """A curve on the ground, by arc length.

    Attributes
    ----------
    kind : str
    s : ndarray of shape (N,)
        Arc-length grid, metres.
    xy : ndarray of shape (N, 2)
        Points on the grid, metres.
    psi : ndarray of shape (N,)
        Tangent direction (heading of travel), radians, unwrapped.
    """

    kind: str
    s: np.ndarray
    xy: np.ndarray
    psi: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def point(self, s: np.ndarray) -> np.ndarray:
        """Positions (n, 2) at arc lengths s (n,) (linear extrapolation beyond the ends)."""
        s = np.asarray(s, float)
        x = np.interp(s, self.s, self.xy[:, 0])
        y = np.interp(s, self.s, self.xy[:, 1])
        p = np.stack([x, y], axis=-1)
        for side, idx in ((s < 0, 0), (s > self.s[-1], -1)):
            if side.any():
                d = np.array([np.cos(self.psi[idx]), np.sin(self.psi[idx])])
                p[side] = self.xy[idx] + (s[side] - self.s[idx])[:, None] * d
        return p

    def heading(self, s: np.ndarray) -> np.ndarray:
        """Tangent directions (n,) at arc lengths s (n,), radians."""
        return np.interp(np.asarray(s, float), self.s, self.psi)


def make_path(kind: str, length: float, radius: float = 5.0, amplitude: float = 2.0,
              wavelength: float = 12.0, start: tuple[float, float] = (0.0, 0.0),
              heading: float = 0.0, ccw: bool = True) -> GroundPath:
    """Build a ground path.

    Parameters
    ----------
    kind : {"straight", "circle", "s_curve"}
    length : float
        Arc length to cover, metres.
    radius : float
        Circle radius, metres (``circle``).
    amplitude, wavelength : float
        S-curve lateral amplitude and wavelength along the path, metres (``s_curve``); the curvature
        is ``kappa_max sin(2 pi s / wavelength)`` with kappa_max chosen so that a full wavelength
        swings about ``amplitude`` to each side.
    start : (x, y)
        First point, metres.
    heading : float
        Initial direction of travel, radians.
    ccw : bool
        Turn counter-clockwise (left) on a circle / first bend of the S-curve.

    Returns
    -------
    GroundPath
    """
    if kind not in PATH_KINDS:
        raise ValueError(f"make_path: unknown path kind {kind!r}; choose one of {PATH_KINDS}")
    if length <= 0:
        raise ValueError(f"make_path: length must be positive, got {length}")
    ds = 0.01
    s = np.arange(0.0, length + 2 * ds, ds)
    sign = 1.0 if ccw else -1.0
    if kind == "straight":
        kappa = np.zeros_like(s)
    elif kind == "circle":
        if radius <= 0.5:
            raise ValueError(f"make_path: circle radius must exceed 0.5 m, got {radius}")
        kappa = np.full_like(s, sign / radius)
    else:
        if wavelength <= 0 or amplitude < 0:
            raise ValueError("make_path: s_curve needs wavelength > 0 and amplitude >= 0")
        # small-angle sine path y = A sin(2 pi x / lambda) has kappa_max = A (2 pi / lambda)^2;
        # a heading oscillating with kappa ~ sin gives lateral swing ~ kappa_max (lambda/2pi)^2
        kappa_max = amplitude * (2 * np.pi / wavelength) ** 2
        # the heading swings +-kappa_max lambda / 2 pi about the start heading; the walker drifts
        # up to 2 * amplitude to one side and comes back each wavelength
        kappa = sign * kappa_max * np.cos(2 * np.pi * s / wavelength)
    psi = heading + np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
    c, sn = np.cos(psi), np.sin(psi)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * ds)]) + start[0]
    y = np.concatenate([[0.0], np.cumsum(0.5 * (sn[1:] + sn[:-1]) * ds)]) + start[1]
    return GroundPath(kind, s, np.stack([x, y], axis=-1), psi)


def resample_motion(root_pos: np.ndarray, rotations: np.ndarray, fps_in: float, fps_out: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Resample a motion in time: root positions linearly, local rotations by quaternion slerp.

    Parameters
    ----------
    root_pos : ndarray of shape (T, 3)
        Metres.
    rotations : ndarray of shape (T, B, 3)
        Local rotation vectors, radians.
    fps_in, fps_out : float
        Frame rates, frames/s.

    Returns
    -------
    root_pos : ndarray of shape (T', 3)
    rotations : ndarray of shape (T', B, 3)
        ``T' = floor((T - 1) * fps_out / fps_in) + 1`` frames at times ``k / fps_out``.
    """
    T = root_pos.shape[0]
    if T < 2:
        raise ValueError("resample_motion: need at least two frames")
    n = int(np.floor((T - 1) * fps_out / fps_in + 1e-9)) + 1
    x = np.arange(n) * (fps_in / fps_out)
    i0 = np.minimum(np.floor(x).astype(int), T - 2)
    w = x - i0
    rp = root_pos[i0] * (1 - w)[:, None] + root_pos[i0 + 1] * w[:, None]
    q = rotvec_to_quat(rotations)
    q0, q1 = q[i0], q[i0 + 1]
    # keep each pair in the same hemisphere before slerp
    q1 = np.where((np.sum(q0 * q1, axis=-1, keepdims=True) < 0), -q1, q1)
    qs = quat_slerp(q0, q1, w[:, None])
    return rp, quat_to_rotvec(qs)


def _pose_descriptor(joints: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Joints relative to the root, in the heading frame, with their velocities: (T, 2 * B * 3)."""
    rel = joints - joints[:, :1]
    Rz = rot_z(-heading)
    loc = np.einsum("tij,tbj->tbi", Rz, rel)
    vel = np.gradient(loc, axis=0)
    return np.concatenate([loc.reshape(len(loc), -1), 3.0 * vel.reshape(len(vel), -1)], axis=1)


def find_loop(joints: np.ndarray, heading: np.ndarray, min_frames: int, margin: int
              ) -> tuple[int, int, float]:
    """Two frames a < b with matching poses (same gait phase), as far apart as practical.

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
    heading : ndarray of shape (T,)
    min_frames : int
        Shortest loop accepted (about one gait cycle).
    margin : int
        Frames kept free before ``a`` and after ``b`` (for blending).

    Returns
    -------
    a, b : int
    cost : float
        RMS pose distance between the two frames (metres-ish, descriptor units).
    """
    T = len(joints)
    if T - 2 * margin <= min_frames:
        raise ValueError(f"find_loop: the motion has {T} frames, too short for a loop of "
                         f"{min_frames} frames with {margin} frames of margin; use a longer trial")
    D = _pose_descriptor(joints, heading)
    ia = np.arange(margin, T - margin)
    dist = np.sqrt(((D[ia, None, :] - D[None, ia, :]) ** 2).mean(axis=2))
    gap = ia[None, :] - ia[:, None]
    valid = gap >= min_frames
    if not valid.any():
        raise ValueError("find_loop: no pair of frames far enough apart")
    cmin = dist[valid].min()
    # prefer long loops among the near-best matches
    good = valid & (dist <= 1.3 * cmin + 1e-9)
    score = np.where(good, gap, -1)
    i, j = np.unravel_index(np.argmax(score), score.shape)
    return int(ia[i]), int(ia[j]), float(dist[i, j])


@dataclass
class LoopedMotion:
    """A motion made longer by repeating a loop.

    Attributes
    ----------
    joints : ndarray of shape (T, B, 3)
    root_rot : ndarray of shape (T, 3, 3)
    source_frame : ndarray of shape (T,), int
        Frame of the input motion each output frame comes from (before blending).
    loop : tuple of int
        ``(a, b)``.
    """

    joints: np.ndarray
    root_rot: np.ndarray
    source_frame: np.ndarray
    loop: tuple[int, int]


def loop_motion(joints: np.ndarray, root_rot: np.ndarray, heading: np.ndarray, n_frames: int,
                loop: tuple[int, int], blend: int = 4) -> LoopedMotion:
    """Repeat frames ``[a, b)`` of a motion, each repetition moved rigidly (yaw + ground shift) so
    that it continues where the previous one ended, with a cross-fade of ``2 * blend`` frames at each
    seam.

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
    root_rot : ndarray of shape (T, 3, 3)
    heading : ndarray of shape (T,)
    n_frames : int
        Output length.
    loop : (a, b)
        From :func:`find_loop`; needs ``a >= blend`` and ``b + blend <= T``.
    blend : int
        Half-width of the cross-fade, frames.

    Returns
    -------
    LoopedMotion
    """
    a, b = loop
    T = len(joints)
    if a < blend or b + blend > T:
        raise ValueError(f"loop_motion: loop {loop} leaves no room for a {blend}-frame blend in {T} frames")
    L = b - a
    yaw = float(heading[b] - heading[a])
    Rl = rot_z(np.asarray(yaw))
    shift = joints[b, 0, :2] - (Rl[:2, :2] @ joints[a, 0, :2])
    k = np.arange(n_frames)
    rep = k // L
    src = a + k % L
    # powers of the rigid loop transform (rotation yaw*n, translation accumulated)
    nrep = int(rep.max()) + 2
    Rn = [np.eye(3)]
    tn = [np.zeros(3)]
    for _ in range(nrep):
        Rn.append(Rl @ Rn[-1])
        tn.append(Rl @ tn[-1] + np.array([shift[0], shift[1], 0.0]))
    Rn, tn = np.array(Rn), np.array(tn)

    def place(n, i):
        J = np.einsum("tij,tbj->tbi", Rn[n], joints[i]) + tn[n][:, None, :]
        return J, Rn[n] @ root_rot[i]

    J, RR = place(rep, src)
    if blend > 0:
        # frames near a seam at k = n L (n >= 1): fade from the previous repetition's continuation
        pos = k % L
        near_end = pos >= L - blend
        near_start = (pos < blend) & (rep >= 1)
        w = np.zeros(n_frames)
        w[near_end] = (pos[near_end] - (L - blend) + 0.5) / (2 * blend)           # 0 .. 0.5
        w[near_start] = 0.5 + (pos[near_start] + 0.5) / (2 * blend)               # 0.5 .. 1
        sel_e = near_end
        sel_s = near_start
        # near the end of repetition n, the alternative is repetition n+1 at source index src - L
        Jalt_e, Ralt_e = place(rep[sel_e] + 1, src[sel_e] - L)
        Jalt_s, Ralt_s = place(rep[sel_s] - 1, src[sel_s] + L)
        # output = (1 - w) * old + w * new, with old = repetition n-1 for seam frames after the cut
        we = w[sel_e]
        J[sel_e] = (1 - we)[:, None, None] * J[sel_e] + we[:, None, None] * Jalt_e
        ws = w[sel_s]
        J[sel_s] = (1 - ws)[:, None, None] * Jalt_s + ws[:, None, None] * J[sel_s]
        RR[sel_e] = _slerp_mats(RR[sel_e], Ralt_e, we)
        RR[sel_s] = _slerp_mats(Ralt_s, RR[sel_s], ws)
    return LoopedMotion(J, RR, src, (a, b))


def _slerp_mats(R0: np.ndarray, R1: np.ndarray, w: np.ndarray) -> np.ndarray:
    q0, q1 = matrix_to_quat(R0), matrix_to_quat(R1)
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    return quat_to_matrix(quat_slerp(q0, q1, w))


def _centerline(root_xy: np.ndarray, window: float) -> np.ndarray:
    """Root path smoothed over about one gait cycle, with linear extrapolation at the ends."""
    T = len(root_xy)
    pad = int(3 * window) + 1
    n = max(2, min(T, int(window)))
    v0 = (root_xy[n - 1] - root_xy[0]) / max(n - 1, 1)
    v1 = (root_xy[-1] - root_xy[-n]) / max(n - 1, 1)
    pre = root_xy[0] - v0 * np.arange(pad, 0, -1)[:, None]
    post = root_xy[-1] + v1 * np.arange(1, pad + 1)[:, None]
    ext = np.concatenate([pre, root_xy, post])
    return smooth(ext, window / 2.0, axis=0)[pad:pad + T]


def bend_to_path(joints: np.ndarray, root_rot: np.ndarray, path: GroundPath, cycle_frames: float,
                 s0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Carry a walk along a ground path.

    The root's horizontal track is smoothed over one gait cycle into a centre line c(t) with arc
    length sigma(t) and direction psi(t); frame t is moved rigidly so that c(t) lands on the path at
    ``s0 + sigma(t)`` and psi(t) turns into the path's direction there. The sway about the centre
    line and the pose are kept (feet slide slightly on tight curves).

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
    root_rot : ndarray of shape (T, 3, 3)
    path : GroundPath
    cycle_frames : float
        Gait cycle length in frames (smoothing window).
    s0 : float
        Arc length where the walk starts, metres.

    Returns
    -------
    joints : ndarray of shape (T, B, 3)
    root_rot : ndarray of shape (T, 3, 3)
    s : ndarray of shape (T,)
        Arc length of each frame's centre-line point on the path, metres.
    """
    c = _centerline(joints[:, 0, :2], cycle_frames)
    dc = np.gradient(c, axis=0)
    psi = np.unwrap(np.arctan2(dc[:, 1], dc[:, 0]))
    psi = smooth(psi, cycle_frames / 2.0)
    seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
    sig = np.concatenate([[0.0], np.cumsum(seg)]) + s0
    P = path.point(sig)
    yaw = path.heading(sig) - psi
    Rz = rot_z(yaw)
    rel = joints - np.concatenate([c, np.zeros((len(c), 1))], axis=1)[:, None, :]
    J = np.einsum("tij,tbj->tbi", Rz, rel)
    J[..., :2] += P[:, None, :]
    return J, Rz @ root_rot, sig


def rigid_place(joints: np.ndarray, root_rot: np.ndarray, heading0: float, target_heading: float,
                target_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Turn a motion about z by ``target_heading - heading0`` and move its first root point to
    ``target_xy`` (a golf swing standing at the origin). Shapes as :func:`bend_to_path`."""
    Rz = rot_z(np.asarray(target_heading - heading0))
    o = np.array([joints[0, 0, 0], joints[0, 0, 1], 0.0])
    J = (joints - o) @ Rz.T
    J[..., :2] += np.asarray(target_xy, float)
    return J, Rz @ root_rot


def root_rotvec(root_rot: np.ndarray) -> np.ndarray:
    """Rotation vectors (T, 3) of root world rotations (T, 3, 3)."""
    return quat_to_rotvec(matrix_to_quat(root_rot))
