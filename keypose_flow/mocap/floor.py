"""Stance detection and floor levelling.

The CMU capture floor is slightly tilted along the walk (subject 07's stance foot rises about 5 cm over a
trial). :func:`level_trial` fits a plane to the stance-foot points and rotates the motion about the
stance points' centroid so that the plane becomes horizontal; the floor height at that centroid is left
as in the file (z = 0 there). Trials whose stance points span less than ``min_extent`` (golf: the feet
never move) are left untouched.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .amc import Trial
from .kinematics import forward_kinematics
from .rotations import matrix_to_rotvec, rotvec_to_matrix
from .skeleton import Skeleton

__all__ = ["stance_mask", "FloorFit", "fit_floor", "level_trial", "FOOT_BONES"]

#: per foot, the bone ends taken as the sole points: ankle (end of tibia) and ball (end of foot);
#: the toe tips are noisy and left out.
FOOT_BONES = (("ltibia", "lfoot"), ("rtibia", "rfoot"))


def stance_mask(skeleton: Skeleton, joints: np.ndarray, fps: float, max_speed: float = 0.3,
                max_rise: float = 0.04) -> np.ndarray:
    """Frames where each foot is planted.

    Parameters
    ----------
    skeleton : Skeleton
    joints : ndarray of shape (T, B, 3)
    fps : float
    max_speed : float
        Largest speed of the ball of the foot in stance, m/s.
    max_rise : float
        Largest height of the ball of the foot above its trial minimum, metres.

    Returns
    -------
    ndarray of shape (T, 2), bool
        Stance of the left and the right foot.
    """
    out = np.zeros((joints.shape[0], 2), bool)
    for k, (_, ball) in enumerate(FOOT_BONES):
        p = joints[:, skeleton.index(ball)]
        v = np.gradient(p, axis=0) * fps
        speed = np.linalg.norm(v, axis=1)
        z = p[:, 2]
        out[:, k] = (speed < max_speed) & (z < np.percentile(z, 5) + max_rise)
    return out


@dataclass(frozen=True)
class FloorFit:
    """A fitted floor plane ``z = z0 + g · (xy − centre)``.

    Attributes
    ----------
    centre : ndarray of shape (2,)
        Centroid of the stance points on the ground, metres.
    z0 : float
        Height of the stance points' plane at the centre (sole points, not the floor), metres.
    gradient : ndarray of shape (2,)
        dz/dx, dz/dy of the plane.
    tilt_deg : float
        Inclination of the plane, degrees.
    n_points : int
        Stance points used.
    """

    centre: np.ndarray
    z0: float
    gradient: np.ndarray
    tilt_deg: float
    n_points: int


def fit_floor(skeleton: Skeleton, joints: np.ndarray, fps: float, min_extent: float = 0.8) -> FloorFit:
    """Least-squares plane through the stance ankle and ball points of both feet.

    The ankle and ball points carry each foot's own constant height; both feet and both points per
    foot share one slope and get their own offsets, so only the slope comes from the fit.
    """
    st = stance_mask(skeleton, joints, fps)
    rows, zs, groups = [], [], []
    g = 0
    for k, pair in enumerate(FOOT_BONES):
        for name in pair:
            p = joints[st[:, k], skeleton.index(name)]
            rows.append(p[:, :2])
            zs.append(p[:, 2])
            groups.append(np.full(len(p), g))
            g += 1
    xy = np.concatenate(rows)
    z = np.concatenate(zs)
    grp = np.concatenate(groups)
    if len(z) < 8:
        return FloorFit(np.zeros(2), 0.0, np.zeros(2), 0.0, int(len(z)))
    centre = xy.mean(axis=0)
    d = xy - centre
    extent = np.ptp(d, axis=0)
    cols = [d[:, i] for i in range(2) if extent[i] >= min_extent]
    idx = [i for i in range(2) if extent[i] >= min_extent]
    Aoff = (grp[:, None] == np.arange(g)[None]).astype(float)
    A = np.column_stack(cols + [Aoff]) if cols else Aoff
    sol, *_ = np.linalg.lstsq(A, z, rcond=None)
    grad = np.zeros(2)
    grad[idx] = sol[:len(idx)]
    z0 = float(np.min(sol[len(idx):]))
    tilt = float(np.degrees(np.arctan(np.linalg.norm(grad))))
    return FloorFit(centre, z0, grad, tilt, int(len(z)))


def level_trial(trial: Trial, min_extent: float = 0.8) -> tuple[Trial, FloorFit]:
    """Rotate a trial so that its stance-foot plane is horizontal.

    The rotation is about the horizontal axis through the stance centroid at its plane height, so the
    floor height there is kept. The root position and the root rotation are changed; the other local
    rotations are not.

    Returns
    -------
    levelled : Trial
    fit : FloorFit
        The plane fitted before levelling.
    """
    J, _ = forward_kinematics(trial.skeleton, trial.root_pos, trial.rotations)
    fit = fit_floor(trial.skeleton, J, trial.fps, min_extent)
    if not np.any(fit.gradient):
        return trial, fit
    n = np.array([-fit.gradient[0], -fit.gradient[1], 1.0])
    n /= np.linalg.norm(n)
    axis = np.cross(n, [0.0, 0.0, 1.0])
    ang = np.arcsin(np.clip(np.linalg.norm(axis), 0.0, 1.0))
    R = rotvec_to_matrix(axis / max(np.linalg.norm(axis), 1e-12) * ang)
    c = np.array([fit.centre[0], fit.centre[1], 0.0])
    root = (trial.root_pos - c) @ R.T + c
    rot = trial.rotations.copy()
    rot[:, 0] = matrix_to_rotvec(R @ rotvec_to_matrix(rot[:, 0]))
    return Trial(trial.skeleton, trial.fps, root, rot, trial.name), fit
