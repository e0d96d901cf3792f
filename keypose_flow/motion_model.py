"""PCA motion models of one activity: Ψ(μ, α) ≈ Θ₀(μ) + Σᵢ αᵢ Θᵢ(μ).

Training (:func:`fit_motion_model`, :func:`train_motion_model`): the training trials are levelled on
their stance feet, cut into samples between key postures (walking: one gait cycle from a left-front
key posture to the next; golf: address → finish with the top of the backswing aligned, plus the stand
before the address and the follow-through and relaxed finish after it, :data:`GOLF_LEAD` and
:data:`GOLF_FOLLOW` swing durations, at the swing's rate; :mod:`keypose_flow.mocap.cycles`), time-warped
linearly so that the key postures align, and resampled at N phases with quaternion slerp
(:mod:`keypose_flow.mocap.cycles`). At every phase k and bone b the *mean rotation* ``Q̄[k, b]`` is the
chordal L2 mean of the samples' rotations; a sample is represented by its deviations
``d = log(Q̄⁻¹ Q)`` (rotation vectors, all far from π, so there is no angle wrap-around) together with
its root offset in the heading frame (forward deviation from uniform progress, lateral, height). The
deviations of bone b are multiplied by its lever arm ``bone_weights[b]`` (metres, :func:`lever_arms`)
and the root offset by ``root_weight`` (1), so that every entry is roughly a displacement in metres and
the noisy, light hand, finger and toe rotations do not dominate the components. PCA of these
N·(3B + 3)-vectors keeps the mean vector, the m
leading eigen-motions (orthonormal), their eigenvalues (variances, the prior's σᵢ²) and every training
sample's coefficients.

Posing (:meth:`MotionModel.pose`): the deviation vector at phase μ is interpolated linearly between the
two nearest phases (cyclically for walking), the mean rotation by slerp, and ``Q = Q̄(μ) exp(d(μ))``.
The root's rotation is relative to the heading (heading 0 faces +x). :meth:`MotionModel.joints` puts
the pose on the ground: ``W_root = Rz(θ) R_rel`` and ``root = (root_xy, 0) + Rz(θ) root_offset``, where
for walking ``root_xy`` is a reference point that advances uniformly along the heading by
:meth:`MotionModel.stride_length` metres per cycle (the stored forward offset is the deviation from
that uniform progress); for golf ``root_xy`` is the root's ground position at address. A golf model's
``key_phases`` (address, top, finish) need not be 0 and 1: μ below the address phase is the stand, above
the finish's the follow-through (models trained before 2026-12-18 have 0 and 1: they span address →
finish only).

The skeleton a model poses by default is the standard skeleton
(:func:`keypose_flow.mocap.standard.standard_skeleton`, CMU topology, mean training proportions,
≈ 1.56 m); pass another CMU-topology skeleton to :meth:`MotionModel.joints` to pose a given subject.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .artefacts.schema import ArtefactError
from .mocap.h5dict import read_group, write_group
from .mocap.kinematics import forward_kinematics
from .mocap.markers import markers_from_joints
from .mocap.rotations import (quat_conjugate, quat_mean, quat_multiply, quat_slerp, quat_to_rotvec,
                              rot_z, rotvec_to_matrix, rotvec_to_quat, matrix_to_rotvec)
from .mocap.skeleton import Skeleton

if TYPE_CHECKING:  # fitting imports scipy.signal; keep importing the model cheap for stage discovery
    from .mocap.cycles import MotionSample
from .mocap.standard import standard_skeleton

__all__ = ["MotionModel", "ModelPose", "fit_motion_model", "train_motion_model", "load_shipped", "lever_arms",
           "collect_samples",
           "save_model", "load_model", "SHIPPED_DIR", "DEFAULT_SAMPLES", "DEFAULT_ROOT_WEIGHT", "GOLF_LEAD",
           "GOLF_FOLLOW", "golf_key_phases", "golf_impact_phase"]

log = logging.getLogger(__name__)

#: where the committed models live
SHIPPED_DIR = Path(__file__).resolve().parent / "data" / "models"
DEFAULT_SAMPLES = 100
#: weight of the root offset (metres) in the PCA vectors; the rotation deviations of bone b are weighted
#: by its lever arm (metres per radian, :func:`lever_arms`), so every entry is roughly a displacement
DEFAULT_ROOT_WEIGHT = 1.0
#: golf: the stand before the address the model spans, in units of the address -> finish duration (the
#: CMU swings stand 0.28-0.79 of it before the take-away; the stand is still, longer ones are held)
GOLF_LEAD = 0.3
#: golf: the follow-through after the finish (hands up, then down), in units of the swing's duration
#: (the CMU trials run on 0.14-0.84 of it; a trial that ends sooner holds its last frame)
GOLF_FOLLOW = 0.6


def lever_arms(skeleton: Skeleton) -> np.ndarray:
    """Per-bone weights (B,) metres: the largest rest-pose distance from the bone's start (for the root,
    the root) to the end of any bone of its subtree — how far a rotation of that bone moves the body."""
    rest = skeleton.rest_joints()
    B = skeleton.n_bones
    desc = [[b] for b in range(B)]
    for b in range(B - 1, 0, -1):
        desc[skeleton.parents[b]] += desc[b]
    start = np.array([rest[max(skeleton.parents[b], 0)] for b in range(B)])
    return np.array([np.linalg.norm(rest[desc[b]] - start[b], axis=1).max() for b in range(B)])


@dataclass(frozen=True, eq=False)
class ModelPose:
    """Poses produced by :meth:`MotionModel.pose`.

    Attributes
    ----------
    rotations : ndarray of shape (n, B, 3)
        Local rotation vectors, radians; the root's relative to heading 0.
    root_offset : ndarray of shape (n, 3)
        Root offset in the heading frame (forward, lateral, height), metres.
    """

    rotations: np.ndarray
    root_offset: np.ndarray


@dataclass(eq=False)
class MotionModel:
    """A PCA motion model (see the module docstring).

    Attributes
    ----------
    activity : str
        ``"walking"`` or ``"golf"``.
    periodic : bool
        True for walking: ``pose`` wraps μ into [0, 1).
    skeleton : Skeleton
        The skeleton posed by default (the standard skeleton).
    phases : ndarray of shape (N,)
        Sampled phases.
    mean_quats : ndarray of shape (N, B, 4)
        Mean rotation per phase and bone.
    mean_vector : ndarray of shape (N, F)
        Mean of the training vectors, F = 3B + 3 (deviations, then weighted root offset).
    components : ndarray of shape (m, N, F)
        Orthonormal eigen-motions.
    eigenvalues : ndarray of shape (m,)
        Variance of the training coefficients along each component (σᵢ²).
    train_coeffs : ndarray of shape (S, m)
    train_names : tuple of str, length S
    train_strides : ndarray of shape (S,)
        Forward progress per cycle, metres (0 for golf).
    train_durations : ndarray of shape (S,)
        Seconds per unit of phase of each sample (walking: per cycle; golf: the address → finish
        seconds divided by ``key_phases[-1] − key_phases[0]``).
    key_names : tuple of str, length K
    key_phases : ndarray of shape (K,)
    bone_weights : ndarray of shape (B,)
        Lever arm of each bone, metres per radian (weights of the rotation deviations).
    root_weight : float
    total_variance : float
        Sum of all training variances (for the fraction explained).
    """

    activity: str
    periodic: bool
    skeleton: Skeleton
    phases: np.ndarray
    mean_quats: np.ndarray
    mean_vector: np.ndarray
    components: np.ndarray
    eigenvalues: np.ndarray
    train_coeffs: np.ndarray
    train_names: tuple
    train_strides: np.ndarray
    train_durations: np.ndarray
    key_names: tuple
    key_phases: np.ndarray
    bone_weights: np.ndarray
    root_weight: float = DEFAULT_ROOT_WEIGHT
    total_variance: float = 0.0

    # ---------------------------------------------------------------- sizes
    @property
    def n_components(self) -> int:
        """Number of components m."""
        return int(self.components.shape[0])

    @property
    def n_samples(self) -> int:
        """Phases per sample N."""
        return int(self.phases.shape[0])

    @property
    def n_bones(self) -> int:
        """Bones B."""
        return int(self.mean_quats.shape[1])

    @property
    def variance_explained(self) -> np.ndarray:
        """Cumulative fraction (m,) of the training variance explained by the first 1 … m components."""
        return np.cumsum(self.eigenvalues) / max(self.total_variance, 1e-300)

    @property
    def sigma(self) -> np.ndarray:
        """Standard deviations σᵢ (m,) of the coefficients."""
        return np.sqrt(self.eigenvalues)

    def truncated(self, m: int) -> "MotionModel":
        """The same model with its first ``m`` components."""
        if not 1 <= m <= self.n_components:
            raise ValueError(f"MotionModel.truncated: m must be in 1..{self.n_components}, got {m}")
        return MotionModel(self.activity, self.periodic, self.skeleton, self.phases, self.mean_quats,
                           self.mean_vector, self.components[:m], self.eigenvalues[:m],
                           self.train_coeffs[:, :m], self.train_names, self.train_strides,
                           self.train_durations, self.key_names, self.key_phases, self.bone_weights,
                           self.root_weight, self.total_variance)

    # ---------------------------------------------------------------- posing
    def _alpha(self, alpha, n: int) -> np.ndarray:
        a = np.asarray(alpha, float)
        if a.ndim == 1:
            a = np.broadcast_to(a, (n, a.shape[0]))
        if a.shape != (n, self.n_components):
            raise ValueError(f"MotionModel({self.activity}): alpha must be ({self.n_components},) or "
                             f"({n}, {self.n_components}), got {np.shape(alpha)}")
        return a

    def _bracket(self, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        N = self.n_samples
        if self.periodic:
            u = np.mod(mu, 1.0) * N
            k0 = np.floor(u).astype(int) % N
            k1 = (k0 + 1) % N
        else:
            u = np.clip(mu, 0.0, 1.0) * (N - 1)
            k0 = np.minimum(np.floor(u).astype(int), N - 2)
            k1 = k0 + 1
        return k0, k1, u - np.floor(u) if self.periodic else u - k0

    def vector(self, mu, alpha) -> np.ndarray:
        """Model vectors (n, F) at phases ``mu`` (n,) for coefficients ``alpha``."""
        mu = np.atleast_1d(np.asarray(mu, float))
        a = self._alpha(alpha, len(mu))
        k0, k1, w = self._bracket(mu)
        v0 = self.mean_vector[k0] + np.einsum("nm,mnf->nf", a, self.components[:, k0])
        v1 = self.mean_vector[k1] + np.einsum("nm,mnf->nf", a, self.components[:, k1])
        return v0 * (1 - w)[:, None] + v1 * w[:, None]

    def pose(self, mu, alpha) -> ModelPose:
        """Local rotations and root offsets at phases ``mu``.

        Parameters
        ----------
        mu : ndarray of shape (n,)
            Phases; wrapped into [0, 1) for a periodic model, clipped to [0, 1] otherwise.
        alpha : ndarray of shape (m,) or (n, m)
            PCA coefficients.

        Returns
        -------
        ModelPose
            ``rotations (n, B, 3)`` (root relative to heading 0) and ``root_offset (n, 3)``.
        """
        mu = np.atleast_1d(np.asarray(mu, float))
        v = self.vector(mu, alpha)
        B = self.n_bones
        k0, k1, w = self._bracket(mu)
        qbar = quat_slerp(self.mean_quats[k0], self.mean_quats[k1], np.broadcast_to(w[:, None], (len(mu), B)))
        dq = rotvec_to_quat(v[:, :3 * B].reshape(-1, B, 3) / self.bone_weights[:, None])
        q = quat_multiply(qbar, dq)
        return ModelPose(quat_to_rotvec(q), v[:, 3 * B:] / self.root_weight)

    def place(self, pose: ModelPose, root_xy, heading) -> tuple[np.ndarray, np.ndarray]:
        """World root positions (n, 3) and rotations (n, B, 3) of a pose set down at ``root_xy``
        (n, 2) facing ``heading`` (n,)."""
        n = pose.rotations.shape[0]
        heading = np.broadcast_to(np.asarray(heading, float), (n,))
        root_xy = np.broadcast_to(np.asarray(root_xy, float), (n, 2))
        Rz = rot_z(heading)
        root = np.concatenate([root_xy, np.zeros((n, 1))], axis=1) + np.einsum("nij,nj->ni", Rz, pose.root_offset)
        rot = pose.rotations.copy()
        rot[:, 0] = matrix_to_rotvec(Rz @ rotvec_to_matrix(pose.rotations[:, 0]))
        return root, rot

    def joints(self, mu, alpha, root_xy, heading, skeleton: Skeleton | None = None) -> np.ndarray:
        """World joint positions.

        Parameters
        ----------
        mu : ndarray of shape (n,)
        alpha : ndarray of shape (m,) or (n, m)
        root_xy : ndarray of shape (n, 2) or (2,)
            Ground reference point, metres (see the module docstring).
        heading : ndarray of shape (n,) or float
            Radians about +z; the body faces ``(cos θ, sin θ)``.
        skeleton : Skeleton, optional
            CMU-topology skeleton to pose (default: the model's standard skeleton).

        Returns
        -------
        ndarray of shape (n, B, 3)
            Metres.
        """
        root, rot = self.place(self.pose(mu, alpha), root_xy, heading)
        return forward_kinematics(skeleton or self.skeleton, root, rot)[0]

    def markers(self, mu, alpha, root_xy, heading, skeleton: Skeleton | None = None) -> np.ndarray:
        """HumanEva markers (n, 15, 3), metres (arguments as :meth:`joints`)."""
        sk = skeleton or self.skeleton
        return markers_from_joints(sk, self.joints(mu, alpha, root_xy, heading, sk))

    def _regress(self, y: np.ndarray, alpha) -> np.ndarray:
        A = np.column_stack([np.ones(len(y)), self.train_coeffs])
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        a = np.atleast_2d(np.asarray(alpha, float))
        return coef[0] + a @ coef[1:]

    def stride_length(self, alpha) -> np.ndarray:
        """Forward progress per cycle (n,) metres for coefficients (m,) or (n, m): a least-squares
        linear fit on the training samples (0 for golf)."""
        if not self.periodic:
            return np.zeros(np.atleast_2d(alpha).shape[0])
        return self._regress(self.train_strides, alpha)

    def cycle_duration(self, alpha) -> np.ndarray:
        """Seconds per unit of phase (n,) (a cycle; golf: the modelled span), linear fit on the training
        samples."""
        return self._regress(self.train_durations, alpha)

    # ---------------------------------------------------------------- encoding
    def encode(self, quats: np.ndarray, root_offset: np.ndarray) -> np.ndarray:
        """A resampled motion (N, B, 4) quaternions + (N, 3) root offsets -> its vector (N, F)."""
        d = quat_to_rotvec(quat_multiply(quat_conjugate(self.mean_quats), quats)) * self.bone_weights[:, None]
        return np.concatenate([d.reshape(d.shape[0], -1), root_offset * self.root_weight], axis=1)

    def project(self, sample: MotionSample) -> np.ndarray:
        """Least-squares coefficients (m,) of a sample resampled at this model's phases."""
        if sample.quats.shape != self.mean_quats.shape:
            raise ValueError(f"MotionModel.project: sample {sample.name} has {sample.quats.shape}, "
                             f"the model needs {self.mean_quats.shape}; cut it with n={self.n_samples}")
        x = self.encode(sample.quats, sample.root_offset) - self.mean_vector
        return self.components.reshape(self.n_components, -1) @ x.ravel()

    # ---------------------------------------------------------------- artefacts
    def to_artefact(self) -> dict:
        """A dict of arrays, scalars and strings (the ``motion_model/pca`` artefact).

        Large arrays are float32 (the model's precision); the rest float64.
        """
        return {
            "activity": self.activity, "periodic": bool(self.periodic),
            "n_components": int(self.n_components), "n_samples": int(self.n_samples),
            "root_weight": float(self.root_weight), "total_variance": float(self.total_variance),
            "phases": self.phases.astype(np.float64),
            "mean_quats": self.mean_quats.astype(np.float32),
            "mean_vector": self.mean_vector.astype(np.float32),
            "components": self.components.astype(np.float32),
            "eigenvalues": self.eigenvalues.astype(np.float64),
            "train_coeffs": self.train_coeffs.astype(np.float64),
            "train_names": np.array(self.train_names, dtype=str),
            "train_strides": self.train_strides.astype(np.float64),
            "train_durations": self.train_durations.astype(np.float64),
            "key_names": np.array(self.key_names, dtype=str),
            "key_phases": self.key_phases.astype(np.float64),
            "bone_weights": self.bone_weights.astype(np.float64),
            "variance_explained": self.variance_explained.astype(np.float64),
            "skeleton": self.skeleton.to_artefact(),
        }

    @classmethod
    def from_artefact(cls, d: dict, where: str = "") -> "MotionModel":
        """Inverse of :meth:`to_artefact`.

        Raises
        ------
        keypose_flow.artefacts.ArtefactError
            Naming the missing field (``where``, e.g. the reading stage and port, prefixes the message).
        """
        if isinstance(d, MotionModel):
            return d
        missing = [k for k in _ARTEFACT_KEYS if k not in d] if isinstance(d, dict) else ["(not a mapping)"]
        if missing:
            raise ArtefactError("motion_model", missing[0], f"missing (a motion model has "
                                f"{', '.join(_ARTEFACT_KEYS)})", "connect the output of motion_model/pca",
                                where)
        f = lambda k: np.asarray(d[k], dtype=np.float64)  # noqa: E731
        strs = lambda k: tuple(str(s) for s in np.atleast_1d(np.asarray(d[k])).tolist())  # noqa: E731
        mq = f("mean_quats")
        mq /= np.linalg.norm(mq, axis=-1, keepdims=True)
        return cls(str(d["activity"]), bool(d["periodic"]), Skeleton.from_artefact(d["skeleton"]),
                   f("phases"), mq, f("mean_vector"), f("components"), f("eigenvalues"),
                   np.atleast_2d(f("train_coeffs")), strs("train_names"), f("train_strides"),
                   f("train_durations"), strs("key_names"), f("key_phases"), f("bone_weights"),
                   float(d["root_weight"]), float(d["total_variance"]))


#: the fields of the ``motion_model`` artefact that :meth:`MotionModel.from_artefact` reads
_ARTEFACT_KEYS = ("activity", "periodic", "skeleton", "phases", "mean_quats", "mean_vector", "components",
                  "eigenvalues", "train_coeffs", "train_names", "train_strides", "train_durations",
                  "key_names", "key_phases", "bone_weights", "root_weight", "total_variance")


# -------------------------------------------------------------------- fitting
def _pca(X: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    mean = X.mean(axis=0)
    Xc = X - mean
    S = X.shape[0]
    _, s, Vt = np.linalg.svd(Xc, full_matrices=False)
    var = s ** 2 / max(S - 1, 1)
    m_eff = min(m, int(np.sum(var > 1e-12 * max(var.max(), 1e-300))))
    V = Vt[:m_eff]
    # deterministic signs: the largest-magnitude entry of each component is positive
    sign = np.sign(V[np.arange(m_eff), np.argmax(np.abs(V), axis=1)])
    V = V * sign[:, None]
    return mean, V, var[:m_eff], Xc @ V.T, float(var.sum())


def fit_motion_model(samples: list[MotionSample], activity: str, n_components: int = 5,
                     key_phases: np.ndarray | None = None, skeleton: Skeleton | None = None,
                     root_weight: float = DEFAULT_ROOT_WEIGHT) -> MotionModel:
    """PCA of resampled motion samples (see the module docstring).

    Parameters
    ----------
    samples : list of MotionSample
        All cut with the same N (``keypose_flow.mocap.cycles.cut_samples``).
    activity : {"walking", "golf"}
    n_components : int
        m; fewer are kept if the samples span fewer dimensions (S − 1 at most).
    key_phases : ndarray of shape (K,), optional
        Phases of ``KEY_NAMES[activity]`` (walking ``[0]``).
    skeleton : Skeleton, optional
        Default: the standard skeleton.
    root_weight : float
        Weight of the root offset (metres) in the PCA vectors.
    """
    if len(samples) < 2:
        raise ValueError(f"fit_motion_model: need at least 2 samples of {activity}, got {len(samples)}")
    periodic = activity == "walking"
    Q = np.stack([s.quats for s in samples])  # (S, N, B, 4)
    qbar = quat_mean(Q, axis=0)
    skeleton = skeleton or standard_skeleton()
    from .mocap.keyposes import KEY_NAMES  # lazy: scipy.signal

    model = MotionModel(activity, periodic, skeleton, samples[0].phases.copy(),
                        qbar, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), (), np.zeros(0),
                        np.zeros(0), KEY_NAMES[activity],
                        np.zeros(1) if key_phases is None else np.asarray(key_phases, float),
                        lever_arms(skeleton), root_weight)
    X = np.stack([model.encode(s.quats, s.root_offset) for s in samples])  # (S, N, F)
    S, N, F = X.shape
    mean, V, var, coeffs, total = _pca(X.reshape(S, -1), n_components)
    if V.shape[0] < n_components:
        log.warning("fit_motion_model(%s): %d samples span only %d components (asked %d)",
                    activity, S, V.shape[0], n_components)
    model.mean_vector = mean.reshape(N, F)
    model.components = V.reshape(-1, N, F)
    model.eigenvalues = var
    model.train_coeffs = coeffs
    model.train_names = tuple(s.name for s in samples)
    model.train_strides = np.array([s.stride for s in samples])
    model.train_durations = np.array([s.duration for s in samples])
    model.total_variance = total
    return model


def golf_impact_phase(model: "MotionModel", alpha=None, n: int = 301) -> float:
    """Phase of the impact of a golf model: the fastest motion of the hands' midpoint between the top and
    the finish (at ``alpha``, default 0: the mean swing). The training swings put it at 0.42–0.50 of the
    way from the top to the finish (the finish key is the hands' first stop, ~0.7 s after the impact)."""
    names = [str(k) for k in model.key_names]
    if model.periodic or "top" not in names or "finish" not in names:
        raise ValueError(f"golf_impact_phase: needs a golf model with top and finish keys, got {names}")
    lo, hi = (float(model.key_phases[names.index(k)]) for k in ("top", "finish"))
    mu = np.linspace(lo, hi, n)
    a = np.zeros(model.n_components) if alpha is None else np.asarray(alpha, float)
    J = model.joints(mu, np.broadcast_to(a, (n, model.n_components)), np.zeros((n, 2)), np.zeros(n))
    sk = model.skeleton
    h = 0.5 * (J[:, sk.index("lhand")] + J[:, sk.index("rhand")])
    k = int(np.argmax(np.linalg.norm(np.diff(h, axis=0), axis=1)))
    return float(0.5 * (mu[k] + mu[k + 1]))


def golf_key_phases(top: float, lead: float = 0.0, follow: float = 0.0) -> np.ndarray:
    """Phases (3,) of address, top and finish of a golf model that spans ``lead`` swing durations of
    stand before the address and ``follow`` after the finish (:mod:`keypose_flow.mocap.cycles`).

    Parameters
    ----------
    top : float
        Fraction of the address → finish time at which the top comes (0 < top < 1).
    lead, follow : float
        Stand and follow-through, in units of the address → finish duration (>= 0).
    """
    if not 0 < top < 1 or lead < 0 or follow < 0:
        raise ValueError(f"golf_key_phases: need 0 < top < 1 and lead, follow >= 0; got {top}, {lead}, {follow}")
    span = 1.0 + lead + follow
    return np.array([lead, lead + top, lead + 1.0]) / span


def collect_samples(trials, activity: str, n: int, lead: float = 0.0, follow: float = 0.0
                    ) -> tuple[list[MotionSample], np.ndarray]:
    """Cut every trial; for golf the top's phase is the mean over the trials.

    ``lead`` and ``follow`` (golf): the stand before the address and the follow-through / relaxed
    finish after the finish that the samples also span, in units of each trial's address → finish
    duration (:func:`golf_key_phases`; 0, 0: address → finish only).

    Returns
    -------
    samples : list of MotionSample
    key_phases : ndarray of shape (K,)
        Phases of ``KEY_NAMES[activity]``.
    """
    from .mocap.cycles import cut_samples, trial_keyframes  # lazy: scipy.signal (fitting only)

    keys = [trial_keyframes(t, activity) for t in trials]
    if activity == "walking":
        bound, key_phases = np.array([0.0, 1.0]), np.array([0.0])
    else:
        tops = [(k[1] - k[0]) / (k[2] - k[0]) for k in keys]
        bound = golf_key_phases(float(np.mean(tops)), lead, follow)
        key_phases = bound
    samples = []
    for t, k in zip(trials, keys):
        samples += cut_samples(t, activity, n, bound, key_frames=k)
    return samples, key_phases


def train_motion_model(cmu_dir: str | Path, activity: str, split: str = "train", n_components: int = 5,
                       samples_per_cycle: int = DEFAULT_SAMPLES, lead: float | None = None,
                       follow: float | None = None) -> MotionModel:
    """Train a model from the CMU folder's ``splits.yaml`` trials (see :func:`fit_motion_model`).

    ``lead`` / ``follow`` (golf; default :data:`GOLF_LEAD` / :data:`GOLF_FOLLOW`): the stand and the
    follow-through the model spans beyond address → finish, in swing durations (:func:`collect_samples`).
    """
    from .mocap.dataset import load_split  # lazy (fitting only)

    lead = GOLF_LEAD if lead is None else float(lead)
    follow = GOLF_FOLLOW if follow is None else float(follow)
    trials = load_split(cmu_dir, activity, split)
    samples, key_phases = collect_samples(trials, activity, samples_per_cycle, lead, follow)
    log.info("%s: %d trials -> %d samples", activity, len(trials), len(samples))
    return fit_motion_model(samples, activity, n_components, key_phases)


# -------------------------------------------------------------------- files
def save_model(model: MotionModel, path: str | Path, provenance: dict | None = None) -> None:
    """Write ``model.to_artefact()`` to an HDF5 file (atomically: temp file, then rename)."""
    import os

    import h5py
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with h5py.File(tmp, "w") as f:
        write_group(f, model.to_artefact())
        if provenance:
            f.attrs["provenance"] = json.dumps(provenance, sort_keys=True)
    os.replace(tmp, path)


def load_model(path: str | Path) -> MotionModel:
    """Read a model written by :func:`save_model`."""
    import h5py
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"load_model: no motion model at {path}; train one with "
                                "`keypose-flow train-motion`")
    with h5py.File(path, "r") as f:
        return MotionModel.from_artefact(read_group(f))


def load_shipped(activity: str) -> MotionModel:
    """The committed model ``keypose_flow/data/models/<activity>.h5`` (walking or golf)."""
    if activity not in ("walking", "golf"):
        raise ValueError(f"load_shipped: unknown activity {activity!r}; known: walking, golf")
    return load_model(SHIPPED_DIR / f"{activity}.h5")
