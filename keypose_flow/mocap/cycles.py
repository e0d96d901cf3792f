"""Cut trials into motion samples between key postures, warp them linearly in time and resample them.

A *motion sample* is one walking cycle (left-front key posture to the next) or one golf swing (address
→ top → finish), resampled at N phases μ with quaternion slerp between the two nearest frames. Time is
warped piecewise linearly so that every key posture lands on its phase (walking: μ = 0 and 1; golf:
address 0, top ``key_phases[1]``, finish 1).

Each sample is expressed in its own *heading frame*:

- walking: the heading θ is the direction of the root's displacement over the cycle; the sample's
  origin is the root's ground position at μ = 0; the root moves forward by ``stride`` metres over the
  cycle. The stored ``root_offset (N, 3)`` is (forward − μ·stride, lateral, height) in that frame, i.e.
  the deviation from uniform progress along the heading plus the root height above the floor. The
  cycle is closed (made exactly periodic) by spreading the small mismatch between its two bounding
  left-front frames linearly over the cycle (``_close_cycle``).
- golf: θ is the body heading (hip line) at address, the origin the root's ground position at address
  and ``root_offset`` (forward, lateral, height); ``stride`` is 0.

Golf, the whole clip. A golf model whose key phases do not start at 0 or end at 1 (address ``φ_a > 0``,
finish ``φ_f < 1``) also spans the stand before the address (μ ∈ [0, φ_a)) and the follow-through and
relaxed finish after it (μ ∈ (φ_f, 1]: the hands rise a little more, then come down). Those two pieces
are *not* warped to key postures (a trial has none there): they run at the swing's own rate, ``(t_f −
t_a) / (φ_f − φ_a)`` frames per unit of phase, so μ = 0 is ``φ_a / (φ_f − φ_a)`` swing durations before
the address and μ = 1 is ``(1 − φ_f) / (φ_f − φ_a)`` after the finish. A trial that starts later or
ends sooner holds its first / last frame there (``resample_trial`` clamps). ``duration`` is then the
seconds per unit of phase (the swing's seconds for φ_a = 0, φ_f = 1).

The root's rotation is stored relative to the heading: ``R_rel = Rz(−θ) · W_root``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .amc import Trial
from .kinematics import forward_kinematics
from .keyposes import find_keyposes
from .markers import heading_from_joints
from .rotations import (matrix_to_quat, quat_conjugate, quat_multiply, quat_slerp, quat_to_rotvec,
                        rot_z, rotvec_to_quat)

__all__ = ["MotionSample", "sample_phases", "warp_times", "resample_trial", "cut_samples",
           "trial_keyframes", "segments_of", "golf_bounds"]


@dataclass(frozen=True, eq=False)
class MotionSample:
    """One resampled cycle or swing in its heading frame.

    Attributes
    ----------
    name : str
        ``"<trial>:<index>"``.
    phases : ndarray of shape (N,)
    quats : ndarray of shape (N, B, 4)
        Local rotations as unit quaternions ``(w, x, y, z)``; the root's relative to the heading.
    root_offset : ndarray of shape (N, 3)
        See the module docstring, metres.
    heading : float
        θ, radians.
    origin_xy : ndarray of shape (2,)
        World ground position of the sample's origin, metres.
    stride : float
        Forward progress over the sample, metres (0 for golf).
    duration : float
        Seconds per unit of phase: from the first to the last key posture (walking; golf spanning only
        address → finish), or that divided by ``φ_f − φ_a`` (golf with the stand and follow-through).
    key_frames : ndarray of shape (K',)
        Trial frames of the key postures that bound and align the sample.
    """

    name: str
    phases: np.ndarray
    quats: np.ndarray
    root_offset: np.ndarray
    heading: float
    origin_xy: np.ndarray
    stride: float
    duration: float
    key_frames: np.ndarray


def _close_cycle(local: np.ndarray, quats: np.ndarray, phases: np.ndarray, stride: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Make a cycle sampled at ``phases`` plus μ = 1 (last row) exactly periodic.

    The poses at μ = 1 and μ = 0 are two different left-front frames and differ slightly. The mismatch
    is spread linearly over the cycle: with ``ε = log(q(1)⁻¹ q(0))`` per bone, ``q(μ) ← q(μ) exp(μ ε)``
    (so that the corrected q(1) equals q(0)), and the root offsets lose ``μ (offset(1) − offset(0))``.
    The μ = 1 row is then dropped. The forward offset is made relative to uniform progress first.
    """
    mu = np.append(phases, 1.0)
    local = local.copy()
    local[:, 0] -= mu * stride
    local -= mu[:, None] * (local[-1] - local[0])[None]
    eps = quat_to_rotvec(quat_multiply(quat_conjugate(quats[-1]), quats[0]))  # (B, 3)
    q = quat_multiply(quats, rotvec_to_quat(mu[:, None, None] * eps[None]))
    return local[:-1], q[:-1]


def sample_phases(n: int, periodic: bool) -> np.ndarray:
    """The N phases of a model: ``k / N`` (periodic) or ``k / (N − 1)``."""
    return np.arange(n) / n if periodic else np.linspace(0.0, 1.0, n)


def warp_times(key_frames: np.ndarray, key_phases: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """Piecewise-linear time warp: fractional frames (N,) at which to sample ``phases``.

    ``key_frames[i]`` maps to ``key_phases[i]`` (both increasing); phases outside are extrapolated
    with the nearest piece.
    """
    kf = np.asarray(key_frames, float)
    kp = np.asarray(key_phases, float)
    seg = np.clip(np.searchsorted(kp, phases, side="right") - 1, 0, len(kp) - 2)
    a = (phases - kp[seg]) / (kp[seg + 1] - kp[seg])
    return kf[seg] + a * (kf[seg + 1] - kf[seg])


def resample_trial(trial: Trial, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (slerp) and root positions (linear) at fractional frames.

    Returns
    -------
    quats : ndarray of shape (N, B, 4)
    root_pos : ndarray of shape (N, 3)
    """
    t = np.clip(np.asarray(times, float), 0, trial.n_frames - 1)
    i0 = np.floor(t).astype(int)
    i1 = np.minimum(i0 + 1, trial.n_frames - 1)
    a = t - i0
    q = rotvec_to_quat(trial.rotations)
    quats = quat_slerp(q[i0], q[i1], np.broadcast_to(a[:, None], (len(t), q.shape[1])))
    root = trial.root_pos[i0] * (1 - a)[:, None] + trial.root_pos[i1] * a[:, None]
    return quats, root


def trial_keyframes(trial: Trial, activity: str) -> np.ndarray:
    """Key-posture frames of a trial (see :mod:`keypose_flow.mocap.keyposes`)."""
    J, _ = forward_kinematics(trial.skeleton, trial.root_pos, trial.rotations)
    return find_keyposes(activity, trial.skeleton, J, trial.fps).frames


def golf_bounds(key_frames: np.ndarray, key_phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Key frames and phases of a golf sample, extended to μ = 0 and μ = 1 at the swing's rate.

    Parameters
    ----------
    key_frames : ndarray of shape (3,)
        Address, top, finish frames of the trial.
    key_phases : ndarray of shape (3,)
        Their phases in the model, increasing, within [0, 1].

    Returns
    -------
    frames : ndarray of shape (K',) float
        Fractional trial frames (may lie outside the trial: the trial's ends are held there).
    phases : ndarray of shape (K',)
        ``key_phases`` with 0 prepended when ``φ_a > 0`` and 1 appended when ``φ_f < 1``.
    """
    kf = np.asarray(key_frames, float)
    kp = np.asarray(key_phases, float)
    if kf.shape != kp.shape or len(kp) < 2 or np.any(np.diff(kp) <= 0) or kp[0] < 0 or kp[-1] > 1:
        raise ValueError(f"golf_bounds: key phases {kp.tolist()} must increase within [0, 1], one per key "
                         f"frame ({kf.tolist()})")
    rate = (kf[-1] - kf[0]) / (kp[-1] - kp[0])          # trial frames per unit of phase
    if kp[0] > 1e-9:
        kf, kp = np.r_[kf[0] - kp[0] * rate, kf], np.r_[0.0, kp]
    if kp[-1] < 1 - 1e-9:
        kf, kp = np.r_[kf, kf[-1] + (1.0 - kp[-1]) * rate], np.r_[kp, 1.0]
    return kf, kp


def segments_of(activity: str, key_frames: np.ndarray) -> list[np.ndarray]:
    """Key frames bounding each sample: consecutive pairs (walking) or the whole swing (golf)."""
    if activity == "walking":
        return [key_frames[i:i + 2] for i in range(len(key_frames) - 1)]
    return [np.asarray(key_frames)]


def cut_samples(trial: Trial, activity: str, n: int, key_phases: np.ndarray,
                key_frames: np.ndarray | None = None, close: bool = True) -> list[MotionSample]:
    """All motion samples of a trial.

    Parameters
    ----------
    trial : Trial
        Levelled trial (the root height is taken as is).
    activity : {"walking", "golf"}
    n : int
        Phases per sample N.
    key_phases : ndarray of shape (K',)
        Phases of the bounding/aligning key postures (walking ``[0, 1]``; golf the model's address, top
        and finish phases, e.g. ``[0, μ_top, 1]``, or with the stand and follow-through
        ``[φ_a, μ_top, φ_f]``: see the module docstring).
    key_frames : ndarray, optional
        Override the automatically found key postures.
    close : bool
        Walking: make each cycle exactly periodic (training); False keeps the motion as captured
        (held-out ground truth), only the forward offset is made relative to uniform progress.

    Returns
    -------
    list of MotionSample
    """
    periodic = activity == "walking"
    kf = trial_keyframes(trial, activity) if key_frames is None else np.asarray(key_frames)
    phases = sample_phases(n, periodic)
    out = []
    for i, seg in enumerate(segments_of(activity, kf)):
        if len(seg) != len(key_phases):
            continue
        if periodic:
            times = warp_times(seg, key_phases, np.append(phases, 1.0))
            per_phase = 1.0
        else:
            bf, bp = golf_bounds(seg, key_phases)
            times = warp_times(bf, bp, phases)
            per_phase = float(key_phases[-1] - key_phases[0])
        quats, root = resample_trial(trial, times)
        if periodic:
            d = trial.root_pos[seg[-1], :2] - trial.root_pos[seg[0], :2]
            theta = float(np.arctan2(d[1], d[0]))
            stride = float(np.linalg.norm(d))
            origin = trial.root_pos[seg[0], :2].copy()
        else:
            a0, a1 = max(seg[0] - 5, 0), seg[0] + 6
            J, _ = forward_kinematics(trial.skeleton, trial.root_pos[a0:a1], trial.rotations[a0:a1])
            h = heading_from_joints(trial.skeleton, J)
            theta = float(np.angle(np.mean(np.exp(1j * h))))
            stride = 0.0
            origin = trial.root_pos[seg[0], :2].copy()
        Rinv = rot_z(-theta)
        local = (np.column_stack([root[:, :2] - origin, root[:, 2]])) @ Rinv.T
        qz = matrix_to_quat(Rinv)
        quats = quats.copy()
        quats[:, 0] = quat_multiply(qz[None], quats[:, 0])
        if periodic and close:
            local, quats = _close_cycle(local, quats, phases, stride)
        elif periodic:
            local, quats = local[:-1].copy(), quats[:-1]
            local[:, 0] -= phases * stride
        out.append(MotionSample(f"{trial.name}:{i}", phases, quats, local, theta, origin, stride,
                                float((seg[-1] - seg[0]) / trial.fps / per_phase), np.asarray(seg)))
    return out
