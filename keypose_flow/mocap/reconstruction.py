"""Held-out reconstruction: how well a motion model represents motions it was not trained on.

Each held-out trial is cut and resampled exactly like the training trials (key postures aligned by
the linear time warp, :mod:`keypose_flow.mocap.cycles`, but walking cycles are not closed: the
ground truth is the motion as captured); each sample is then represented by the model
with its best coefficients α — first the least-squares projection in the model's PCA space, then
(``refine=True``) a Gauss–Newton refinement of α and, for walking, of a phase shift, minimising the
root-relative marker error. Both the sample and its reconstruction are posed on the trial's own skeleton
in the sample's heading frame, so the error measures the motion model, not the subject's size.

The error of a sample is the mean over its N phases and the 15 HumanEva markers of the Euclidean
distance after subtracting each pose's pelvis marker (mm).

This module takes the model as an argument (any object with the :class:`keypose_flow.motion_model.
MotionModel` interface) so that ``keypose_flow.mocap`` does not import the layer above it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .amc import Trial
from .cycles import MotionSample, cut_samples, trial_keyframes
from .kinematics import forward_kinematics
from .markers import PELVIS, markers_from_joints
from .rotations import quat_to_rotvec

__all__ = ["SampleFit", "sample_markers", "fit_sample", "reconstruct_trials"]


@dataclass(frozen=True)
class SampleFit:
    """Best representation of one held-out sample.

    Attributes
    ----------
    name : str
    alpha : ndarray of shape (m,)
    phase_shift : float
        Added to the model phases (walking; 0 for golf).
    error_mm : float
        Mean root-relative marker error, millimetres.
    projection_error_mm : float
        The same error with the plain PCA projection (before refinement).
    """

    name: str
    alpha: np.ndarray
    phase_shift: float
    error_mm: float
    projection_error_mm: float


def _root_relative(skeleton, rotations: np.ndarray, root_offset: np.ndarray) -> np.ndarray:
    J, _ = forward_kinematics(skeleton, root_offset, rotations)
    M = markers_from_joints(skeleton, J)
    return M - M[:, PELVIS:PELVIS + 1]


def sample_markers(skeleton, sample: MotionSample) -> np.ndarray:
    """Root-relative markers (N, 15, 3) of a sample on ``skeleton``, heading frame, metres."""
    return _root_relative(skeleton, quat_to_rotvec(sample.quats), sample.root_offset)


def _model_markers(model, skeleton, mu, alpha) -> np.ndarray:
    p = model.pose(mu, alpha)
    return _root_relative(skeleton, p.rotations, p.root_offset)


def _err_mm(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b, axis=-1).mean() * 1000.0)


def fit_sample(model, skeleton, sample: MotionSample, refine: bool = True, max_nfev: int = 60
               ) -> SampleFit:
    """Best α (and phase shift for a periodic model) for one sample (see the module docstring)."""
    truth = sample_markers(skeleton, sample)
    mu = model.phases
    a0 = model.project(sample)
    e0 = _err_mm(_model_markers(model, skeleton, mu, a0), truth)
    if not refine:
        return SampleFit(sample.name, a0, 0.0, e0, e0)
    sig = np.sqrt(np.maximum(model.eigenvalues, 1e-12))
    periodic = model.periodic

    def resid(x):
        a = a0 + x[:model.n_components] * sig
        shift = x[-1] * 0.02 if periodic else 0.0
        return (_model_markers(model, skeleton, mu + shift, a) - truth).ravel()

    x0 = np.zeros(model.n_components + (1 if periodic else 0))
    res = least_squares(resid, x0, method="lm" if len(x0) <= truth.size else "trf", max_nfev=max_nfev * (len(x0) + 1),
                        x_scale=1.0)
    a = a0 + res.x[:model.n_components] * sig
    shift = float(res.x[-1] * 0.02) if periodic else 0.0
    e = _err_mm(_model_markers(model, skeleton, mu + shift, a), truth)
    if e > e0:  # never worse than the projection
        return SampleFit(sample.name, a0, 0.0, e0, e0)
    return SampleFit(sample.name, a, shift, e, e0)


def reconstruct_trials(model, trials: list[Trial], refine: bool = True) -> list[SampleFit]:
    """Fit every sample of every trial (cut at the model's N and key phases)."""
    bound = np.array([0.0, 1.0]) if model.periodic else np.asarray(model.key_phases, float)
    out = []
    for tr in trials:
        kf = trial_keyframes(tr, model.activity)
        for s in cut_samples(tr, model.activity, model.n_samples, bound, key_frames=kf, close=False):
            out.append(fit_sample(model, tr.skeleton, s, refine))
    return out
