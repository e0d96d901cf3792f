"""Foot contact: stance labels, foot-sliding and foot-height metrics, and contact penalty terms.

Foot points. Each foot is tracked at two points of the CMU skeleton (``joints[:, b]`` is the end of
bone b): the **ankle** (end of ``l/rtibia``) and the **ball** (end of ``l/rfoot``). The toe tips (ends
of ``l/rtoes``) are left out: they are noisy in the CMU data (see :mod:`keypose_flow.mocap.floor`) and
the motion models weight them down. Points are ordered ``(foot, point)`` with foot 0 = left, 1 = right
and point 0 = ankle, 1 = ball (:data:`FOOT_BONES`).

Ground. The world frame is z up with the ground plane at z = 0 (metres). A joint centre never touches
the ground: a planted ankle sits about 7 cm above it and a planted ball about 3 cm. These *clearances*
(:data:`CLEARANCE`) are the median heights of the planted points over the CMU walking training trials
(:func:`measure_clearance` recomputes them); the height of a foot point "above the ground" is
``z - clearance``.

Stance. A point is planted where it is low (height above the ground below ``height_on``) and slow
(horizontal speed below ``speed_on``); it stays planted until it rises above ``height_off`` or moves
faster than ``speed_off`` (hysteresis), and planted runs shorter than ``min_duration`` are dropped. A
foot is in stance when either of its points is planted. A heel strike plants the ankle first, the ball
follows, and at heel-off only the ball stays planted: metrics and penalties therefore use the planted
*points*, not the whole foot.

Metrics (:func:`foot_metrics`): foot sliding = mean horizontal speed of a foot's planted points between
consecutive planted frames (cm/s); foot height error = mean ``|z - clearance|`` of the planted points
(cm); the duty factor (fraction of frames in stance) and the number of stance phases per foot.

Penalties for a refinement objective: :class:`FootContactTerm` (walking: planted points stay on the
ground and do not slide) and :class:`PlantedFeetTerm` (golf: the foot points planted in the motion
model's own swing, :func:`swing_stance`, stay on the ground and do not drift; or both feet planted
throughout). Both are built once from the stance labels and then called on the candidate joints of every objective
evaluation (a few vectorised numpy operations on the 4 foot points).

The refiner's foot term of each window (:class:`WindowFootTerms`): walking — the stance labels detected
on the initial motion of the whole track, either following the candidate's phase (:class:`PhaseFootTerm`,
``foot_labels: phase``) or fixed at the initialisation's frames (``init``); a point planted at the frame a
window shares with the previous one pays for its displacement from the previous window's refined pose
there. Golf — the foot points the motion model's own swing keeps planted (:func:`golf_stance`: at the
window's initial α, a point is planted where it stays within 3 cm above and 5 cm beside its address
position, so the lead heel may lift at the top and the trailing foot roll onto its toes after impact) do
not drift from their mean planted position (:func:`golf_foot_term`; ``foot_labels: all`` — every point
planted throughout, heights at the clearance — is the earlier term, which holds the trailing heel down at
the finish).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from .mocap.skeleton import Skeleton

__all__ = ["FOOT_BONES", "FOOT_NAMES", "POINT_NAMES", "CLEARANCE", "Contacts", "foot_points",
           "detect_contacts", "hysteresis", "mask_runs", "drop_short_runs", "run_starts", "foot_metrics",
           "FootContactTerm", "PlantedFeetTerm", "swing_stance", "foot_contact_penalty", "planted_feet_penalty",
           "measure_clearance", "foot_drift_cm", "evaluate_feet", "PhaseFootTerm", "phase_stance_table",
           "golf_stance", "golf_foot_term", "WindowFootTerms", "DepthAnchorTerm", "SumTerm"]

#: bones whose ends are the foot points: per foot (left, right), the ankle and the ball
FOOT_BONES: tuple[tuple[str, str], ...] = (("ltibia", "lfoot"), ("rtibia", "rfoot"))
FOOT_NAMES = ("left", "right")
POINT_NAMES = ("ankle", "ball")

#: height above the ground (metres) of the ankle and the ball joint centres of a planted foot: median
#: over the planted frames of the CMU walking training trials (:func:`measure_clearance`, 1 mm)
CLEARANCE = np.array([0.071, 0.034])

#: frame rate the penalty sums are expressed at (see :class:`FootContactTerm`)
REFERENCE_FPS = 25.0


def foot_points(skeleton: Skeleton, joints: np.ndarray) -> np.ndarray:
    """The four foot points.

    Parameters
    ----------
    skeleton : Skeleton
        CMU topology.
    joints : ndarray of shape (T, B, 3)
        World joint positions, metres, z up.

    Returns
    -------
    ndarray of shape (T, 2, 2, 3)
        ``[t, foot, point]`` with foot (left, right) and point (ankle, ball), metres.
    """
    joints = np.asarray(joints, float)
    if joints.ndim != 3 or joints.shape[1:] != (skeleton.n_bones, 3):
        raise ValueError(f"foot_points: joints must be (T, {skeleton.n_bones}, 3) for skeleton "
                         f"{skeleton.name!r}, got {joints.shape}")
    idx = np.array([[skeleton.index(b) for b in pair] for pair in FOOT_BONES])
    return joints[:, idx]


def hysteresis(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Two-threshold switch along axis 0: True from a frame where ``on`` until the next ``off``.

    Parameters
    ----------
    on, off : ndarray of shape (T, ...) bool
        Must not both be True at a frame (a frame that is neither keeps the previous state; the state
        before the first event is False).

    Returns
    -------
    ndarray of shape (T, ...) bool
    """
    on = np.asarray(on, bool)
    off = np.asarray(off, bool)
    if on.shape != off.shape:
        raise ValueError(f"hysteresis: on {on.shape} and off {off.shape} must have the same shape")
    if np.any(on & off):
        raise ValueError("hysteresis: 'on' and 'off' are both True at some frame; choose the 'on' "
                         "thresholds inside the 'off' ones")
    T = on.shape[0]
    t = np.arange(T).reshape((T,) + (1,) * (on.ndim - 1))
    last = np.maximum.accumulate(np.where(on | off, t, -1), axis=0)
    state = np.take_along_axis(on, np.maximum(last, 0), axis=0)
    return state & (last >= 0)


def mask_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True per column of a (T, K) mask: (column, start, stop) arrays (stop exclusive)."""
    m = np.asarray(mask, bool).reshape(mask.shape[0], -1).T
    d = np.diff(np.pad(m, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    k, starts = np.nonzero(d == 1)
    _, stops = np.nonzero(d == -1)
    return k, starts, stops


def drop_short_runs(mask: np.ndarray, min_length: int, interior_only: bool = False) -> np.ndarray:
    """``mask`` (T, ...) bool with every run of True shorter than ``min_length`` frames set False
    (with ``interior_only``, runs touching the first or the last frame are kept)."""
    mask = np.asarray(mask, bool)
    if min_length <= 1 or mask.size == 0:
        return mask.copy()
    T = mask.shape[0]
    flat = mask.reshape(T, -1)
    k, starts, stops = mask_runs(flat)
    short = (stops - starts) < min_length
    if interior_only:
        short &= (starts > 0) & (stops < T)
    delta = np.zeros((flat.shape[1], T + 1), np.int64)
    np.add.at(delta, (k[short], starts[short]), 1)
    np.add.at(delta, (k[short], stops[short]), -1)
    cut = np.cumsum(delta, axis=1)[:, :T].T > 0
    return (flat & ~cut).reshape(mask.shape)


def run_starts(mask: np.ndarray) -> np.ndarray:
    """Number of runs of True per column of ``mask`` (T, ...) -> (...) int."""
    mask = np.asarray(mask, bool)
    k, _, _ = mask_runs(mask.reshape(mask.shape[0], -1))
    return np.bincount(k, minlength=int(np.prod(mask.shape[1:], dtype=int))).reshape(mask.shape[1:])


@dataclass(frozen=True)
class Contacts:
    """Stance labels of a motion.

    Attributes
    ----------
    points : ndarray of shape (T, 2, 2) bool
        Planted, per frame, foot (left, right) and point (ankle, ball).
    fps : float
        Frames per second of the motion.
    clearance : ndarray of shape (2,)
        Heights (metres) of the planted ankle and ball above the ground used for the labels.
    """

    points: np.ndarray
    fps: float
    clearance: np.ndarray

    @property
    def stance(self) -> np.ndarray:
        """(T, 2) bool: a foot is in stance when either of its points is planted."""
        return self.points.any(axis=2)

    def duty_factor(self) -> np.ndarray:
        """(2,) fraction of frames each foot is in stance."""
        return self.stance.mean(axis=0)

    def n_phases(self) -> np.ndarray:
        """(2,) number of stance phases (runs of stance frames) per foot."""
        return run_starts(self.stance)

    def window(self, start: int, stop: int) -> "Contacts":
        """The labels of frames ``start:stop`` (e.g. one refinement window)."""
        return Contacts(self.points[start:stop], self.fps, self.clearance)

    def to_artefact(self) -> dict:
        return {"points": self.points.copy(), "stance": self.stance, "fps": float(self.fps),
                "clearance": np.asarray(self.clearance, float).copy(),
                "foot_names": np.array(FOOT_NAMES), "point_names": np.array(POINT_NAMES)}


def detect_contacts(skeleton: Skeleton, joints: np.ndarray, fps: float, *,
                    clearance: Iterable[float] = CLEARANCE, ground: str = "absolute",
                    height_on: float = 0.03, height_off: float = 0.05, speed_on: float = 0.50,
                    speed_off: float = 1.00, min_duration: float = 0.10, min_gap: float = 0.10
                    ) -> Contacts:
    """Stance labels from low height and low horizontal speed, with hysteresis.

    Parameters
    ----------
    skeleton : Skeleton
        CMU topology.
    joints : ndarray of shape (T, B, 3)
        World joint positions, metres, z up, ground at z = 0.
    fps : float
        Frames per second.
    clearance : (ankle, ball) metres
        Heights of the planted points above the ground (``ground="absolute"``).
    ground : {"absolute", "lowest"}
        ``"absolute"``: height above the ground is ``z - clearance`` (world frame with the ground at
        z = 0, as every recovered motion is). ``"lowest"``: each point's height is measured from its
        own 5th-percentile height over the motion (for mocap whose floor is not exactly z = 0).
    height_on, height_off : float
        A point becomes planted below ``height_on`` and stops being planted above ``height_off``
        (metres above the ground; ``height_on <= height_off``).
    speed_on, speed_off : float
        The same for the horizontal speed, m/s (``speed_on <= speed_off``).
    min_duration : float
        Planted runs shorter than this (seconds) are dropped.
    min_gap : float
        Breaks inside a planted run shorter than this (seconds) are filled first (a hiccup of the
        mocap or of the estimate does not split a stance).

    Returns
    -------
    Contacts
    """
    if not fps > 0:
        raise ValueError(f"detect_contacts: fps must be positive, got {fps}")
    if not (height_on <= height_off and speed_on <= speed_off):
        raise ValueError(f"detect_contacts: need height_on <= height_off and speed_on <= speed_off, got "
                         f"{height_on}/{height_off} m and {speed_on}/{speed_off} m/s")
    clearance = np.asarray(list(clearance), float)
    P = foot_points(skeleton, joints)  # (T, 2, 2, 3)
    T = P.shape[0]
    if ground == "absolute":
        h = P[..., 2] - clearance
    elif ground == "lowest":
        h = P[..., 2] - np.percentile(P[..., 2], 5, axis=0) if T else P[..., 2]
    else:
        raise ValueError(f"detect_contacts: ground must be 'absolute' or 'lowest', got {ground!r}")
    if T < 2:
        return Contacts(np.zeros((T, 2, 2), bool), float(fps), clearance)
    v = np.linalg.norm(np.gradient(P[..., :2], axis=0), axis=-1) * fps  # (T, 2, 2) m/s
    on = (h < height_on) & (v < speed_on)
    off = (h > height_off) | (v > speed_off)
    planted = hysteresis(on, off)
    planted = ~drop_short_runs(~planted, int(round(min_gap * fps)), interior_only=True)
    planted = drop_short_runs(planted, int(round(min_duration * fps)))
    return Contacts(planted, float(fps), clearance)


def _as_points_mask(stance: np.ndarray | Contacts, T: int) -> np.ndarray:
    if isinstance(stance, Contacts):
        m = stance.points
    else:
        m = np.asarray(stance, bool)
        if m.ndim == 2:  # (T, 2) per foot: both points of a foot in stance
            m = np.repeat(m[:, :, None], 2, axis=2)
    if m.shape != (T, 2, 2):
        raise ValueError(f"foot contact: stance labels must be (T, 2) per foot or (T, 2, 2) per foot "
                         f"point (or a Contacts) for T = {T} frames, got {m.shape}")
    return m


def foot_metrics(skeleton: Skeleton, joints: np.ndarray, fps: float,
                 contacts: Contacts | np.ndarray | None = None, clearance: Iterable[float] = CLEARANCE,
                 **detect_kw) -> dict:
    """Foot sliding and foot height error in stance.

    Parameters
    ----------
    skeleton : Skeleton
    joints : ndarray of shape (T, B, 3)
        World metres, ground at z = 0.
    fps : float
    contacts : Contacts or ndarray of shape (T, 2, 2) / (T, 2) bool, optional
        Stance labels (e.g. of the ground truth, or of the initialisation, to compare motions on the
        same frames); default: :func:`detect_contacts` on ``joints`` (with ``detect_kw``).
    clearance : (ankle, ball) metres

    Returns
    -------
    dict
        ``sliding_cm_s (2,)`` mean horizontal speed of the planted points per foot (cm/s, over pairs of
        consecutive planted frames), ``height_cm (2,)`` mean ``|z - clearance|`` of the planted points
        (cm), ``duty_factor (2,)``, ``n_phases (2,)``, and the means over both feet ``sliding_cm_s_mean``,
        ``height_cm_mean`` (NaN where a foot is never in stance).
    """
    clearance = np.asarray(list(clearance), float)
    P = foot_points(skeleton, joints)
    T = P.shape[0]
    if contacts is None:
        contacts = detect_contacts(skeleton, joints, fps, clearance=clearance, **detect_kw)
    m = _as_points_mask(contacts, T)
    pair = m[1:] & m[:-1]                                         # (T-1, 2, 2)
    speed = np.linalg.norm(np.diff(P[..., :2], axis=0), axis=-1) * fps
    with np.errstate(invalid="ignore", divide="ignore"):
        sliding = (speed * pair).sum(axis=(0, 2)) / pair.sum(axis=(0, 2))
        height = (np.abs(P[..., 2] - clearance) * m).sum(axis=(0, 2)) / m.sum(axis=(0, 2))
    stance = m.any(axis=2)
    n_pair = pair.sum(axis=(0, 2))
    n_pts = m.sum(axis=(0, 2))
    return {"sliding_cm_s": 100.0 * sliding, "height_cm": 100.0 * height,
            "duty_factor": stance.mean(axis=0) if T else np.zeros(2), "n_phases": run_starts(stance),
            "sliding_cm_s_mean": float(100.0 * (speed * pair).sum() / n_pair.sum()) if n_pair.sum() else float("nan"),
            "height_cm_mean": float(100.0 * (np.abs(P[..., 2] - clearance) * m).sum() / n_pts.sum())
            if n_pts.sum() else float("nan")}


class FootContactTerm:
    """Walking penalty: planted foot points stay on the ground and do not slide.

    ``cost(joints) = s · [w_height Σ_{(t,p) planted} (z − c_p)² +
    w_slide Σ_{(t,p), (t+1,p) planted} |xy(t+1) − xy(t)|²]`` in metres², with ``s = 25 / fps`` for the
    height sum and ``s = fps / 25`` for the sliding sum, so that both have the same size at any frame
    rate for the same heights and sliding *speeds* (at 25 frames/s: plain sums).

    Parameters
    ----------
    skeleton : Skeleton
        The skeleton the candidate joints are posed on (CMU topology).
    stance : Contacts or ndarray of shape (T, 2, 2) or (T, 2) bool
        Stance labels of the T frames the candidate covers (e.g. ``detect_contacts`` on the
        initialisation, ``.window(t0, t1)`` for one refinement window). Per-foot labels (T, 2) apply to
        both points of the foot (per-point labels are better: the ankle rises at heel-off).
    fps : float
    clearance : (ankle, ball) metres
    w_height, w_slide : float
        Weights of the two sums.
    previous : (joints (B, 3), planted (2, 2) bool), optional
        The fixed frame just before the candidate's first frame (e.g. the last frame of the previous,
        already refined window) and its labels: a point planted there and in the first frame also pays
        for its displacement across the join, so consecutive windows do not jump apart.
    """

    def __init__(self, skeleton: Skeleton, stance, fps: float, clearance: Iterable[float] = CLEARANCE,
                 w_height: float = 1.0, w_slide: float = 1.0, previous: tuple | None = None):
        if not fps > 0:
            raise ValueError(f"FootContactTerm: fps must be positive, got {fps}")
        T = (stance.points if isinstance(stance, Contacts) else np.asarray(stance)).shape[0]
        m = _as_points_mask(stance, T)
        self.n_frames = T
        self.bones = np.array([[skeleton.index(b) for b in pair] for pair in FOOT_BONES]).ravel()  # (4,)
        self.n_bones = skeleton.n_bones
        mf = m.reshape(T, 4)
        self._t, self._p = np.nonzero(mf)                         # planted (frame, point)
        self._c = np.tile(np.asarray(list(clearance), float), 2)[self._p]
        pair = mf[1:] & mf[:-1]
        self._pt, self._pp = np.nonzero(pair)                     # pairs (t, t+1) planted
        self.wh = float(w_height) * REFERENCE_FPS / fps
        self.ws = float(w_slide) * fps / REFERENCE_FPS
        self._prev_p = np.zeros(0, np.int64)
        self._prev_xy = np.zeros((0, 2))
        if previous is not None:
            pj, pm = previous
            pj = np.asarray(pj, float)
            pm = np.asarray(pm, bool).reshape(-1)
            if pj.shape != (self.n_bones, 3) or pm.shape != (4,):
                raise ValueError(f"FootContactTerm: previous must be (joints ({self.n_bones}, 3), planted "
                                 f"(2, 2)), got {pj.shape} and {np.shape(previous[1])}")
            if T:
                self._prev_p = np.flatnonzero(pm & mf[0])
                self._prev_xy = pj[self.bones][self._prev_p, :2]

    @classmethod
    def from_sigmas(cls, skeleton: Skeleton, stance, fps: float, sigma_height: float = 0.02,
                    sigma_speed: float = 0.05, clearance: Iterable[float] = CLEARANCE,
                    previous: tuple | None = None) -> "FootContactTerm":
        """The term as a Gaussian negative log-likelihood: planted heights ~ N(0, sigma_height²)
        (metres) and sliding speeds ~ N(0, sigma_speed²) (m/s), i.e. ``w_height = 1 / (2 σ_h²)`` and
        ``w_slide = 1 / (2 (σ_v / 25)²)`` (the displacement per frame at 25 frames/s)."""
        return cls(skeleton, stance, fps, clearance, w_height=0.5 / sigma_height ** 2,
                   w_slide=0.5 / (sigma_speed / REFERENCE_FPS) ** 2, previous=previous)

    def __call__(self, joints: np.ndarray) -> float:
        """The penalty of candidate joints (T, B, 3) (metres², see the class docstring)."""
        if joints.shape[:2] != (self.n_frames, self.n_bones):
            raise ValueError(f"FootContactTerm: built for ({self.n_frames}, {self.n_bones}, 3) joints, "
                             f"called with {joints.shape}")
        t = self.terms(joints)
        return t["height"] + t["slide"]

    def terms(self, joints: np.ndarray) -> dict[str, float]:
        """The two weighted sums separately: ``height`` and ``slide`` (metres²)."""
        F = joints[:, self.bones]                                  # (T, 4, 3)
        z = F[self._t, self._p, 2] - self._c
        d = F[self._pt + 1, self._pp, :2] - F[self._pt, self._pp, :2]
        slide = float((d * d).sum())
        if self._prev_p.size:
            e = F[0, self._prev_p, :2] - self._prev_xy
            slide += float((e * e).sum())
        return {"height": self.wh * float(z @ z), "slide": self.ws * slide}


class PlantedFeetTerm:
    """Golf penalty: the planted foot points stay on the ground and do not drift.

    ``cost(joints) = (25 / fps) Σ_{(t,p) planted} [w_height (z − c_p)² + w_drift |xy_p(t) − a_p|²]``
    (metres²), where ``a_p`` is the anchor of point p: given, or the mean position of the point over
    its planted frames of the candidate (then only drift, not the stance location, is penalised).

    Which points are planted when comes from ``planted``: by default every foot point at every frame
    (both feet planted throughout); :func:`swing_stance` gives the labels of the motion model's own
    swing, in which the lead heel lifts at the top and the trailing foot rolls onto its toes after
    impact (the CMU golfers' trailing ankle rises ~15 cm at the finish, and a term that holds it down
    pulls the whole swing off the truth).

    Parameters
    ----------
    skeleton : Skeleton
    fps : float
    clearance : (ankle, ball) metres
    w_height, w_drift : float
    anchor : ndarray of shape (2, 2, 2), optional
        Ground positions (foot, point, xy) the feet must stay at, metres.
    planted : ndarray of shape (T, 2, 2) or (T, 2) bool, optional
        Stance labels of the T frames the candidate covers (per foot point, or per foot); default all
        planted (then any T).
    """

    def __init__(self, skeleton: Skeleton, fps: float, clearance: Iterable[float] = CLEARANCE,
                 w_height: float = 1.0, w_drift: float = 1.0, anchor: np.ndarray | None = None,
                 planted: np.ndarray | None = None):
        if not fps > 0:
            raise ValueError(f"PlantedFeetTerm: fps must be positive, got {fps}")
        self.bones = np.array([[skeleton.index(b) for b in pair] for pair in FOOT_BONES]).ravel()
        self.n_bones = skeleton.n_bones
        self._c = np.tile(np.asarray(list(clearance), float), 2)
        self.anchor = None if anchor is None else np.asarray(anchor, float).reshape(4, 2)
        s = REFERENCE_FPS / fps
        self.wh, self.wd = float(w_height) * s, float(w_drift) * s
        self.planted = None
        if planted is not None:
            m = np.asarray(planted, bool)
            m = _as_points_mask(m, m.shape[0] if m.ndim else 0).reshape(-1, 4)
            self.planted = m
            self._w = m.astype(float)                               # (T, 4)
            self._n = np.maximum(self._w.sum(axis=0), 1.0)          # planted frames per point

    @classmethod
    def from_sigmas(cls, skeleton: Skeleton, fps: float, sigma_height: float = 0.02,
                    sigma_drift: float = 0.03, clearance: Iterable[float] = CLEARANCE,
                    anchor: np.ndarray | None = None, planted: np.ndarray | None = None
                    ) -> "PlantedFeetTerm":
        """Gaussian negative log-likelihood form: ``w = 1 / (2 σ²)`` with σ in metres."""
        return cls(skeleton, fps, clearance, w_height=0.5 / sigma_height ** 2,
                   w_drift=0.5 / sigma_drift ** 2, anchor=anchor, planted=planted)

    def __call__(self, joints: np.ndarray) -> float:
        """The penalty of candidate joints (T, B, 3), metres²."""
        t = self.terms(joints)
        return t["height"] + t["drift"]

    def terms(self, joints: np.ndarray) -> dict[str, float]:
        """The two weighted sums separately: ``height`` and ``drift`` (metres²)."""
        if joints.ndim != 3 or joints.shape[1] != self.n_bones:
            raise ValueError(f"PlantedFeetTerm: joints must be (T, {self.n_bones}, 3), got {joints.shape}")
        F = joints[:, self.bones]
        if self.planted is not None and len(F) != len(self.planted):
            raise ValueError(f"PlantedFeetTerm: built for {len(self.planted)} frames of stance labels, "
                             f"called with {len(F)}")
        z = F[..., 2] - self._c
        if self.planted is None:
            a = F[..., :2].mean(axis=0) if self.anchor is None else self.anchor
            d = F[..., :2] - a
            return {"height": self.wh * float((z * z).sum()), "drift": self.wd * float((d * d).sum())}
        w = self._w
        a = ((F[..., :2] * w[..., None]).sum(axis=0) / self._n[:, None] if self.anchor is None
             else self.anchor)
        d = F[..., :2] - a
        return {"height": self.wh * float((w * z * z).sum()),
                "drift": self.wd * float((w * (d * d).sum(axis=-1)).sum())}


def swing_stance(skeleton: Skeleton, joints: np.ndarray, rise: float = 0.03, shift: float = 0.05,
                 reference: int = 0) -> np.ndarray:
    """Stance labels of a golf swing: the foot points that stay where they were at address.

    A point is planted at a frame where it is at most ``rise`` above and at most ``shift`` away
    (horizontally) from where it was at the ``reference`` frame (the address). Applied to the motion
    model's own swing this keeps the lead foot planted except while its heel lifts at the top, and
    releases the trailing foot once it rolls onto its toes after impact; heights are relative to the
    swing's own address so the labels do not depend on how high the model stands.

    Parameters
    ----------
    skeleton : Skeleton
        CMU topology.
    joints : ndarray of shape (T, B, 3)
        A swing's joints, metres, z up (e.g. the motion model on a dense phase grid).
    rise, shift : float
        Metres.
    reference : int
        Frame of the address pose.

    Returns
    -------
    ndarray of shape (T, 2, 2) bool
        Planted per frame, foot (left, right) and point (ankle, ball).
    """
    if not (rise > 0 and shift > 0):
        raise ValueError(f"swing_stance: rise and shift must be positive, got {rise} and {shift} m")
    P = foot_points(skeleton, joints)
    if P.shape[0] == 0:
        return np.zeros((0, 2, 2), bool)
    P0 = P[reference]
    up = P[..., 2] - P0[..., 2]
    away = np.linalg.norm(P[..., :2] - P0[..., :2], axis=-1)
    return (up <= rise) & (away <= shift)


def foot_contact_penalty(joints: np.ndarray, stance, fps: float, skeleton: Skeleton | None = None,
                         **kw) -> float:
    """One-off :class:`FootContactTerm` (build the class once inside an objective instead)."""
    from .mocap.standard import standard_skeleton
    return FootContactTerm(skeleton or standard_skeleton(), stance, fps, **kw)(np.asarray(joints, float))


def planted_feet_penalty(joints: np.ndarray, fps: float, skeleton: Skeleton | None = None, **kw) -> float:
    """One-off :class:`PlantedFeetTerm`."""
    from .mocap.standard import standard_skeleton
    return PlantedFeetTerm(skeleton or standard_skeleton(), fps, **kw)(np.asarray(joints, float))


def measure_clearance(cmu_dir: str | Path, activity: str = "walking", split: str = "train",
                      **detect_kw) -> np.ndarray:
    """Median height (ankle, ball) of the planted points over a CMU split, metres (:data:`CLEARANCE`).

    The trials are levelled (:func:`keypose_flow.mocap.load_split`); labels use ``ground="lowest"``.
    """
    from .mocap.dataset import load_split
    from .mocap.kinematics import forward_kinematics
    zs = [[], []]
    for tr in load_split(cmu_dir, activity, split):
        J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
        c = detect_contacts(tr.skeleton, J, tr.fps, ground="lowest", **detect_kw)
        P = foot_points(tr.skeleton, J)
        for p in range(2):
            zs[p].append(P[:, :, p, 2][c.points[:, :, p]])
    return np.array([np.median(np.concatenate(z)) for z in zs])


def foot_drift_cm(skeleton: Skeleton, joints: np.ndarray) -> np.ndarray:
    """RMS horizontal distance (2, 2) of each foot point from its mean position over the frames, cm
    (golf: the feet should not move at all)."""
    P = foot_points(skeleton, joints)[..., :2]
    if P.shape[0] == 0:
        return np.full((2, 2), np.nan)
    return 100.0 * np.sqrt(((P - P.mean(axis=0)) ** 2).sum(axis=-1).mean(axis=0))


def evaluate_feet(poses: dict, scene: dict, skeleton: Skeleton | None = None, labels: str = "auto",
                  **detect_kw) -> dict:
    """Foot metrics of a ``poses`` artefact on its scene, as flat scalars for an evaluation artefact.

    Parameters
    ----------
    poses : dict
        ``joints (T, B, 3)`` world metres, optional ``valid (T,)``.
    scene : dict
        ``fps`` and optional ``groundtruth`` with ``joints (T, B, 3)`` (CMU topology).
    skeleton : Skeleton, optional
        The CMU-topology skeleton (default: the standard one; only bone names are used).
    labels : {"auto", "groundtruth", "self"}
        Stance labels: those of the ground-truth joints (``"auto"`` when present), or of the poses.

    Returns
    -------
    dict
        ``foot_sliding_cm_s``, ``foot_height_cm``, ``foot_drift_cm`` (mean RMS drift of the four points,
        cm) and ``foot_duty`` of the poses over their valid frames; with ground truth also
        ``gt_foot_sliding_cm_s``, ``gt_foot_height_cm``, ``gt_foot_drift_cm`` (same labels);
        ``foot_labels`` names the labels used.
    """
    from .mocap.standard import standard_skeleton

    skeleton = skeleton or standard_skeleton()
    fps = float(scene["fps"])
    J = np.asarray(poses["joints"], float)
    valid = np.asarray(poses.get("valid", np.ones(len(J), bool)), bool)
    gt = scene.get("groundtruth") if isinstance(scene.get("groundtruth"), dict) else None
    G = np.asarray(gt["joints"], float) if gt is not None and "joints" in gt else None
    if labels not in ("auto", "groundtruth", "self"):
        raise ValueError(f"evaluate_feet: labels must be 'auto', 'groundtruth' or 'self', got {labels!r}")
    if labels == "groundtruth" and G is None:
        raise ValueError("evaluate_feet: labels='groundtruth' but the scene has no groundtruth/joints")
    if G is not None and G.shape[:2] != J.shape[:2]:
        raise ValueError(f"evaluate_feet: poses {J.shape} and ground-truth joints {G.shape} differ")
    use_gt = G is not None and labels != "self"
    src = G[valid] if use_gt else J[valid]
    c = detect_contacts(skeleton, src, fps, **detect_kw)
    m = foot_metrics(skeleton, J[valid], fps, c)
    out = {"foot_sliding_cm_s": m["sliding_cm_s_mean"], "foot_height_cm": m["height_cm_mean"],
           "foot_drift_cm": float(np.nanmean(foot_drift_cm(skeleton, J[valid]))),
           "foot_duty": float(np.mean(m["duty_factor"])), "foot_labels": "groundtruth" if use_gt else "self"}
    if G is not None:
        g = foot_metrics(skeleton, G[valid], fps, c)
        out.update(gt_foot_sliding_cm_s=g["sliding_cm_s_mean"], gt_foot_height_cm=g["height_cm_mean"],
                   gt_foot_drift_cm=float(np.nanmean(foot_drift_cm(skeleton, G[valid]))))
    return out


# --- the refiner's foot term of each window ---------------------------------------------------------

class PhaseFootTerm:
    """Walking foot term whose stance labels follow the candidate's phase.

    The labels of frame t are those of the motion model at the candidate's phase μ(t) (a table over
    phase bins, learnt from the initial motion), so a refinement that shifts the phase moves the
    stances with it instead of being pinned to the initialisation's phase error.

    Parameters
    ----------
    skeleton : Skeleton
    table : ndarray of shape (n_bins, 2, 2) bool
        Planted (foot, point) per phase bin.
    fps : float
    sigma_height, sigma_speed : float
        Metres, m/s (:meth:`FootContactTerm.from_sigmas`).
    previous : (joints (B, 3), phase float), optional
        The previous window's refined pose at the shared frame and its phase.
    """

    uses_phase = True

    def __init__(self, skeleton: Skeleton, table: np.ndarray, fps: float, sigma_height: float,
                 sigma_speed: float, previous: tuple | None = None, clearance: Iterable[float] = CLEARANCE):
        if not fps > 0:
            raise ValueError(f"PhaseFootTerm: fps must be positive, got {fps}")
        self.skeleton = skeleton
        self.clearance = np.asarray(list(clearance), float)
        self.table = np.asarray(table, bool)
        self.fps = float(fps)
        self.sigma_height, self.sigma_speed = float(sigma_height), float(sigma_speed)
        self.previous = None if previous is None else (np.asarray(previous[0], float),
                                                       self.labels(np.array([previous[1]]))[0])
        # everything FootContactTerm.from_sigmas(skeleton, labels, ...) derives from its arguments but
        # the labels, computed once (building that term at every evaluation cost 0.45 s of a refine stage)
        self.bones = np.array([[skeleton.index(b) for b in pair] for pair in FOOT_BONES]).ravel()  # (4,)
        self.n_bones = skeleton.n_bones
        self._c4 = np.tile(self.clearance, 2)                                                    # (4,)
        self.wh = float(0.5 / self.sigma_height ** 2) * REFERENCE_FPS / self.fps
        self.ws = float(0.5 / (self.sigma_speed / REFERENCE_FPS) ** 2) * self.fps / REFERENCE_FPS
        self._prev = None
        if self.previous is not None:
            pj, pm = self.previous
            if pj.shape != (self.n_bones, 3):
                raise ValueError(f"PhaseFootTerm: previous must be (joints ({self.n_bones}, 3), phase), "
                                 f"got joints of shape {pj.shape}")
            self._prev = (pj[self.bones][:, :2], np.asarray(pm, bool).reshape(4))

    def labels(self, phase: np.ndarray) -> np.ndarray:
        """(n, 2, 2) planted labels at phases (n,)."""
        nb = len(self.table)
        return self.table[np.clip((np.mod(phase, 1.0) * nb).astype(int), 0, nb - 1)]

    def __call__(self, joints: np.ndarray, phase: np.ndarray) -> float:
        """The penalty of candidate joints (T, B, 3) at phases (T,): the value of
        ``FootContactTerm.from_sigmas(skeleton, self.labels(phase), ...)(joints)``, bit for bit, without
        building that term (the same index sums in the same order)."""
        phase = np.asarray(phase, float)
        if joints.shape[:2] != (len(phase), self.n_bones):
            raise ValueError(f"PhaseFootTerm: joints must be ({len(phase)}, {self.n_bones}, 3) for "
                             f"{len(phase)} phases, got {joints.shape}")
        mf = self.labels(phase).reshape(len(phase), 4)
        t, p = np.nonzero(mf)
        pt, pp = np.nonzero(mf[1:] & mf[:-1])
        b = self.bones
        z = joints[t, b[p], 2] - self._c4[p]
        bp = b[pp]
        d = joints[pt + 1, bp, :2] - joints[pt, bp, :2]
        slide = float((d * d).sum())
        if self._prev is not None and len(phase):
            prev_p = np.flatnonzero(self._prev[1] & mf[0])
            if prev_p.size:
                e = joints[0, b[prev_p], :2] - self._prev[0][prev_p]
                slide += float((e * e).sum())
        return self.wh * float(z @ z) + self.ws * slide


def phase_stance_table(contacts: Contacts, phase: np.ndarray, valid: np.ndarray, n_bins: int = 50) -> np.ndarray:
    """Majority stance labels (n_bins, 2, 2) per phase bin from labelled frames (``valid`` (T,) bool)."""
    pts = np.asarray(contacts.points, float)[valid]
    b = np.clip((np.mod(np.asarray(phase)[valid], 1.0) * n_bins).astype(int), 0, n_bins - 1)
    cnt = np.bincount(b, minlength=n_bins).astype(float)
    s = np.stack([np.bincount(b, weights=pts[:, i, j], minlength=n_bins) for i in range(2)
                  for j in range(2)], -1).reshape(n_bins, 2, 2)
    frac = s / np.maximum(cnt, 1)[:, None, None]
    empty = cnt == 0
    if empty.any() and (~empty).any():            # fill empty bins from the nearest filled one
        idx = np.flatnonzero(~empty)
        near = idx[np.argmin(np.abs(((np.arange(n_bins)[:, None] - idx[None]) + n_bins / 2) % n_bins
                                    - n_bins / 2), axis=1)]
        frac = frac[near]
    return frac > 0.5


def _model_joints(model, phase, alpha, root_xy, heading) -> np.ndarray:
    return model.joints(np.asarray(phase, float), np.asarray(alpha, float), np.asarray(root_xy, float),
                        np.asarray(heading, float))


def golf_stance(model, alpha: np.ndarray, phase: np.ndarray, **swing_kw) -> np.ndarray:
    """Stance labels (n, 2, 2) of golf frames at phases ``phase`` (n,): those of the motion model's own
    swing at coefficients ``alpha`` (m,), sampled on the model's phase grid and labelled by
    :func:`swing_stance` (address = phase 0), looked up at the nearest grid phase."""
    grid = np.asarray(model.phases, float)
    J = _model_joints(model, grid, np.broadcast_to(np.asarray(alpha, float), (len(grid), model.n_components)),
                      np.zeros((len(grid), 2)), np.zeros(len(grid)))
    table = swing_stance(model.skeleton, J, reference=int(np.argmin(grid)), **swing_kw)
    ph = np.clip(np.asarray(phase, float), grid.min(), grid.max())
    k = np.clip(np.searchsorted(grid, ph), 1, len(grid) - 1)
    k = np.where(np.abs(grid[k - 1] - ph) <= np.abs(grid[k] - ph), k - 1, k)
    return table[k]


def golf_foot_term(model, alpha: np.ndarray, phase: np.ndarray, fps: float, settings) -> "PlantedFeetTerm":
    """The foot term of one golf window (frames with initial ``alpha`` (n, m) and ``phase`` (n,)).

    ``settings.foot_labels`` ``"phase"``/``"init"`` (the model's swing at the window's mean initial α)
    or ``"mean"`` (at α = 0): :func:`golf_stance` labels, and the planted points pay for their drift from
    their mean planted position only (σ ``foot_sigma_drift``). There is no height term: the golf
    parameters (α, a rotation and a shift of the whole swing) cannot move the feet up or down except by
    bending the pose (docs/world.md). ``"all"``: the earlier term, every point planted throughout with
    heights at the clearance (σ ``foot_sigma_height``).
    """
    if settings.foot_labels == "all":
        return PlantedFeetTerm.from_sigmas(model.skeleton, fps, sigma_height=settings.foot_sigma_height,
                                           sigma_drift=settings.foot_sigma_drift)
    a = np.zeros(model.n_components) if settings.foot_labels == "mean" else np.asarray(alpha).mean(axis=0)
    planted = golf_stance(model, a, phase)
    return PlantedFeetTerm(model.skeleton, fps, w_height=0.0,
                           w_drift=0.5 / settings.foot_sigma_drift ** 2, planted=planted)


class DepthAnchorTerm:
    """The depth the ground contact gave (:mod:`keypose_flow.placement`): the root's position along each
    frame's horizontal line of sight stays near the placed one.

    ``0.5 · Σ_t ((root_t − target_t) · e_t / σ)²`` over the window's frames, in nats like the other
    terms: ``e_t`` the unit horizontal direction from frame t's camera centre to the target, ``root_t``
    the candidate's root (``joints[:, 0]``). Across the line of sight and in height the term is flat:
    only the depth, which a single view measures worst from the silhouettes (a body whose shape is not
    the person's fits them best a few centimetres too far or too near), is held.

    Parameters
    ----------
    target : ndarray of shape (n, 2)
        The placed root's ground position per frame, metres.
    direction : ndarray of shape (n, 2)
        Unit horizontal lines of sight.
    sigma : float or ndarray of shape (n,)
        Metres, per frame (inf: that frame is free).
    """

    uses_phase = False

    def __init__(self, target: np.ndarray, direction: np.ndarray, sigma):
        sigma = np.broadcast_to(np.asarray(sigma, float), (len(np.asarray(target)),))
        if not (sigma > 0).all():
            raise ValueError(f"DepthAnchorTerm: sigma must be positive (metres, inf: free), got {sigma}")
        self.target = np.asarray(target, float)
        self.direction = np.asarray(direction, float)
        self.w = 0.5 / sigma ** 2

    def __call__(self, joints: np.ndarray, phase: np.ndarray | None = None) -> float:
        d = ((np.asarray(joints, float)[:, 0, :2] - self.target) * self.direction).sum(axis=1)
        return float((self.w * d * d).sum())


class SumTerm:
    """The sum of a window's terms on the joints (a term with ``uses_phase`` also gets the phase)."""

    def __init__(self, *terms):
        self.terms = [t for t in terms if t is not None]
        self.uses_phase = any(getattr(t, "uses_phase", False) for t in self.terms)

    def __call__(self, joints: np.ndarray, phase: np.ndarray | None = None) -> float:
        return float(sum(t(joints, phase) if getattr(t, "uses_phase", False) else t(joints) for t in self.terms))


class WindowFootTerms:
    """The foot term of every refinement window of one track.

    Parameters
    ----------
    model : MotionModel
    init : InitialMotion
        The track's initial motion (T frames): walking labels are detected on it.
    fps : float
        Frames per second of the video.
    settings : RefineSettings
        ``foot_contact``, ``foot_labels``, ``foot_sigma_height``, ``foot_sigma_speed``,
        ``foot_sigma_drift``; ``depth_sigma`` (metres, 0: off) for the depth anchor.
    body_scale : float
        The person's size / the standard body's (the joints of the initial motion are scaled by it).
    camera_centres : ndarray of shape (T, 3), optional
        Each frame's camera centre, metres: with it and ``depth_uncertainty`` (and ``settings.depth_sigma
        > 0``) every window's term also holds the root's depth at the initial motion's
        (:class:`DepthAnchorTerm`) — the poses the ground contact placed (``placement/*``).
    depth_uncertainty : ndarray of shape (T,), optional
        The placed depths' uncertainty, metres (inf: not placed); the anchor's σ per frame is
        ``hypot(depth_sigma, depth_uncertainty)``.
    """

    def __init__(self, model, init, fps: float | None, settings, body_scale: float = 1.0,
                 camera_centres: np.ndarray | None = None, depth_uncertainty: np.ndarray | None = None):
        self.model, self.init, self.fps, self.settings = model, init, fps, settings
        self.body_scale = float(body_scale)
        #: the planted points' heights scale with the body (the standard clearances times the scale)
        self.clearance = CLEARANCE * self.body_scale
        self.depth = None
        sigma = float(getattr(settings, "depth_sigma", 0.0) or 0.0)
        if camera_centres is not None and depth_uncertainty is not None and sigma > 0:
            sigma = np.hypot(sigma, np.asarray(depth_uncertainty, float))
            from .refine.poses import body_joints
            root = body_joints(model, init.phase, init.alpha, init.root_xy, init.heading, self.body_scale)[:, 0, :2]
            e = root - np.asarray(camera_centres, float)[:, :2]
            e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)
            self.depth = (root, e, sigma)
        self.periodic = bool(model.periodic)
        self.on = bool(settings.foot_contact)
        allowed = ("phase", "init") if self.periodic else ("phase", "init", "mean", "all")
        if settings.foot_labels not in allowed:
            raise ValueError(f"refine_track: foot_labels must be one of {allowed} for "
                             f"{'walking' if self.periodic else 'golf'}, got {settings.foot_labels!r}")
        if self.on and not (fps and fps > 0):
            raise ValueError("refine_track: the foot term needs the video's fps (pass fps=scene['fps'] or "
                             "settings.foot_contact=False)")
        self.contacts = self.table = None
        if self.on and self.periodic:
            J0 = _model_joints(model, init.phase, init.alpha, init.root_xy, init.heading)
            if self.body_scale != 1.0:
                from .refine.poses import scale_about_ground
                J0 = scale_about_ground(J0, init.root_xy, self.body_scale)
            self.contacts = detect_contacts(model.skeleton, J0, fps, clearance=self.clearance)
            if settings.foot_labels == "phase":
                valid = init.valid if init.valid.any() else np.ones(len(init.phase), bool)
                self.table = phase_stance_table(self.contacts, init.phase, valid)

    def _with_depth(self, term, ta: int, tb: int):
        if self.depth is None:
            return term
        root, e, sigma = self.depth
        sl = slice(ta, tb + 1)
        sig = np.broadcast_to(np.asarray(sigma, float), (len(root),))[sl]
        if not np.isfinite(sig).any():
            return term
        return SumTerm(term, DepthAnchorTerm(root[sl], e[sl], sig))

    def window(self, ta: int, tb: int, previous: tuple | None = None):
        """The term of the frames ``ta..tb`` (inclusive) — the foot term plus the depth anchor when
        there is one — or None when both are off.

        ``previous``: walking, ``(joints (B, 3), phase)`` of the previous window's refined pose at the
        shared frame ``ta``.
        """
        return self._with_depth(self._foot_window(ta, tb, previous), ta, tb)

    def _foot_window(self, ta: int, tb: int, previous: tuple | None = None):
        if not self.on:
            return None
        s = self.settings
        if not self.periodic:
            sl = slice(ta, tb + 1)
            return golf_foot_term(self.model, self.init.alpha[sl], self.init.phase[sl], self.fps, s)
        if self.table is not None:
            return PhaseFootTerm(self.model.skeleton, self.table, self.fps, s.foot_sigma_height,
                                 s.foot_sigma_speed, previous=previous, clearance=self.clearance)
        prev = None if previous is None else (previous[0], self.contacts.points[ta])
        return FootContactTerm.from_sigmas(self.model.skeleton, self.contacts.window(ta, tb + 1), self.fps,
                                           sigma_height=s.foot_sigma_height, sigma_speed=s.foot_sigma_speed,
                                           clearance=self.clearance, previous=prev)

    def end_window(self, ta: int, tb: int):
        """The term of an extrapolated end window: the phase-following labels (None with ``init``
        labels or the term off), plus the depth anchor when there is one."""
        if not self.on or self.table is None:
            return self._with_depth(None, ta, tb)
        s = self.settings
        return self._with_depth(PhaseFootTerm(self.model.skeleton, self.table, self.fps, s.foot_sigma_height,
                                              s.foot_sigma_speed, clearance=self.clearance), ta, tb)
