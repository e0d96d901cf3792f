"""Refine a whole track window by window (step 9 of DESIGN.md).

Walking: one window per pair of consecutive retained detections, frames ``t_a..t_b`` inclusive,
refined in time order; window k+1 starts from the refined end state of window k. Independently
refined windows jumped 17-24 cm in the one frame across each join (docs/world.md); ``continuity``
makes the root path continuous across the shared frame:

* ``"average"`` (default): after all windows are refined, the two estimates of each shared state —
  window k's ``g_end`` and window k+1's ``g_start``, ``(X, Y, θ)`` — are replaced by their mean in both
  windows, which are decoded again (their paths bend to meet; nothing is re-optimised);
* ``"fixed"``: window k+1's ``g_start`` is held at window k's refined ``g_end`` during its refinement
  (an error at the end of window k then propagates; worse MPJPE in our measurements);
* ``"none"``: the windows' own estimates.

A frame shared by two windows keeps the later window's value.

With ``foot_contact`` (default) each window's objective gets a foot term (:mod:`keypose_flow.feet`):
walking — the stance labels detected on the initial motion of the whole track; planted points stay at
their clearance above z = 0 and do not slide, and a point planted at the shared frame pays for its
displacement from the previous window's refined pose there; golf — the foot points the motion model's
own swing keeps planted (:func:`golf_stance`: at the window's initial α, a point is planted where it
stays within 3 cm above and 5 cm beside its address position, so the lead heel may lift at the top and
the trailing foot roll onto its toes after impact) do not drift from their mean planted position
(:func:`golf_foot_term`; ``foot_labels: all`` — every point planted throughout, heights at the
clearance — is the earlier term, which holds the trailing heel down at the finish). Golf: one window per swing (consecutive detections
with increasing key phase), from its first to its last detection.
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from ..params import param
from .initialize import InitialMotion
from .likelihood import PixelLikelihood
from .objective import Objective, model_joints
from .optimize import RefineResult, refine
from .parametrisation import GolfParametrisation, WalkingParametrisation

__all__ = ["RefineSettings", "TrackRefinement", "track_windows", "refine_track", "build_objective",
           "FixedParameters", "foot_terms", "golf_stance", "golf_foot_term"]

log = logging.getLogger(__name__)


@dataclass
class RefineSettings:
    """The objective's and the windows' settings, shared by the refiners (their stages' parameters;
    docs/refine.md gives the reasons for the defaults)."""

    lam: float = param(10.0, "λ of Eq. 16: weight of the squared facing-vs-moving angle, per frame per rad^2")
    prior_weight: float = param(1.0, "weight of the α prior of Eq. 7")
    state_weight: float = param(-1.0, "weight of the root states' pull towards the detections; -1: 0 for "
                                      "walking, 1 for golf")
    stride: int = param(2, "keep one pixel in stride x stride in the likelihood (labels rendered at 1/stride)")
    sigma: float = param(12.0, "background Gaussian standard deviation, levels (<= 0: estimated robustly "
                               "from the window)")
    outlier: float = param(0.05, "weight of the uniform outlier density in the background model")
    seed: int = param(0, "seed of the stage's random generator")
    foot_contact: bool = param(True, "foot-contact term in the objective (keypose_flow.feet); false: the "
                                     "ablation")
    foot_labels: str = param("phase", "stance labels of the foot term. Walking: 'phase' (the model's stances "
                                      "at the candidate's phase) or 'init' (the initialisation's frames); "
                                      "golf: 'phase'/'init' (the model's swing at the initial α), 'mean' "
                                      "(at α = 0) or 'all' (every foot point planted)",
                             choices=("phase", "init", "mean", "all"))
    foot_sigma_height: float = param(0.06, "foot term: standard deviation of a planted point's height, metres")
    foot_sigma_speed: float = param(5.0, "foot term, walking: standard deviation of a planted point's sliding "
                                         "speed, m/s")
    foot_sigma_drift: float = param(0.05, "foot term, golf: standard deviation of a foot point's drift, metres")
    continuity: str = param("average", "walking joins: the shared state of consecutive windows becomes the "
                                       "mean of their two estimates ('average'), window k's end ('fixed'), "
                                       "or stays as refined ('none')", choices=("average", "fixed", "none"))


@dataclass
class TrackRefinement:
    """Refined per-frame motion (arrays of length T) plus the optimisation record."""

    phase: np.ndarray
    alpha: np.ndarray
    root_xy: np.ndarray
    heading: np.ndarray
    trace: np.ndarray
    n_evals: int
    results: list[RefineResult]
    windows: list[tuple[int, int]]
    #: per window: the objective's terms at the start point and at the result (dicts)
    terms_start: list[dict] = field(default_factory=list)
    terms_end: list[dict] = field(default_factory=list)


class FixedParameters:
    """The objective over a subset of the parameters, the others held at fixed values.

    Parameters
    ----------
    fun : callable
        ``fun(x (d,)) -> float``.
    x_full : ndarray of shape (d,)
        Values of the fixed parameters (the free ones are overwritten).
    free : ndarray of shape (d,) bool
    """

    def __init__(self, fun, x_full: np.ndarray, free: np.ndarray):
        self.fun = fun
        self.x_full = np.array(x_full, float)
        self.free = np.asarray(free, bool)

    def expand(self, z: np.ndarray) -> np.ndarray:
        """Full parameters (d,) from the free ones (n_free,)."""
        x = self.x_full.copy()
        x[self.free] = z
        return x

    def __call__(self, z: np.ndarray) -> float:
        return self.fun(self.expand(z))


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
        Metres, m/s (:meth:`keypose_flow.feet.FootContactTerm.from_sigmas`).
    previous : (joints (B, 3), phase float), optional
        The previous window's refined pose at the shared frame and its phase.
    """

    uses_phase = True

    def __init__(self, skeleton, table: np.ndarray, fps: float, sigma_height: float, sigma_speed: float,
                 previous: tuple | None = None):
        self.skeleton = skeleton
        self.table = np.asarray(table, bool)
        self.fps = float(fps)
        self.sigma_height, self.sigma_speed = float(sigma_height), float(sigma_speed)
        self.previous = None if previous is None else (np.asarray(previous[0], float),
                                                       self.labels(np.array([previous[1]]))[0])

    def labels(self, phase: np.ndarray) -> np.ndarray:
        """(n, 2, 2) planted labels at phases (n,)."""
        nb = len(self.table)
        return self.table[np.clip((np.mod(phase, 1.0) * nb).astype(int), 0, nb - 1)]

    def __call__(self, joints: np.ndarray, phase: np.ndarray) -> float:
        from ..feet import FootContactTerm
        return FootContactTerm.from_sigmas(self.skeleton, self.labels(phase), self.fps,
                                           sigma_height=self.sigma_height, sigma_speed=self.sigma_speed,
                                           previous=self.previous)(joints)


def phase_stance_table(contacts, phase: np.ndarray, valid: np.ndarray, n_bins: int = 50) -> np.ndarray:
    """Majority stance labels (n_bins, 2, 2) per phase bin from labelled frames."""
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


def foot_terms(model, init: InitialMotion, fps: float, settings: RefineSettings):
    """Per-track foot labels for the walking term (``Contacts`` of the initial motion), or None.

    Returns ``(contacts, J0)``: the stance labels detected on the initial motion and its joints
    (T, B, 3), or ``(None, None)`` for golf or when the foot term is off.
    """
    if not settings.foot_contact or not model.periodic:
        return None, None
    from ..feet import detect_contacts
    J0 = model_joints(model, init.phase, init.alpha, init.root_xy, init.heading)
    return detect_contacts(model.skeleton, J0, fps), J0


def golf_stance(model, alpha: np.ndarray, phase: np.ndarray, **swing_kw) -> np.ndarray:
    """Stance labels (n, 2, 2) of golf frames at phases ``phase`` (n,): those of the motion model's own
    swing at coefficients ``alpha`` (m,), sampled on the model's phase grid and labelled by
    :func:`keypose_flow.feet.swing_stance` (address = phase 0), looked up at the nearest grid phase."""
    from ..feet import swing_stance
    grid = np.asarray(model.phases, float)
    J = model_joints(model, grid, np.broadcast_to(np.asarray(alpha, float), (len(grid), model.n_components)),
                     np.zeros((len(grid), 2)), np.zeros(len(grid)))
    table = swing_stance(model.skeleton, J, reference=int(np.argmin(grid)), **swing_kw)
    ph = np.clip(np.asarray(phase, float), grid.min(), grid.max())
    k = np.clip(np.searchsorted(grid, ph), 1, len(grid) - 1)
    k = np.where(np.abs(grid[k - 1] - ph) <= np.abs(grid[k] - ph), k - 1, k)
    return table[k]


def golf_foot_term(model, alpha: np.ndarray, phase: np.ndarray, fps: float, settings: RefineSettings):
    """The foot term of one golf window (frames with initial ``alpha`` (n, m) and ``phase`` (n,)).

    ``foot_labels`` ``"phase"``/``"init"`` (the model's swing at the window's mean initial α) or
    ``"mean"`` (at α = 0): :func:`golf_stance` labels, and the planted points pay for their drift from
    their mean planted position only (σ ``foot_sigma_drift``). There is no height term: the golf
    parameters (α, a rotation and a shift of the whole swing) cannot move the feet up or down except by
    bending the pose, and measured on the 9 eval runs a height term at the clearance (σ 0.06 m) cost
    3 mm more MPJPE for 0.06 cm less height error (docs/world.md). ``"all"``: the earlier term, every
    point planted throughout with heights at the clearance (σ ``foot_sigma_height``).
    """
    from ..feet import PlantedFeetTerm
    if settings.foot_labels == "all":
        return PlantedFeetTerm.from_sigmas(model.skeleton, fps, sigma_height=settings.foot_sigma_height,
                                           sigma_drift=settings.foot_sigma_drift)
    a = np.zeros(model.n_components) if settings.foot_labels == "mean" else np.asarray(alpha).mean(axis=0)
    planted = golf_stance(model, a, phase)
    return PlantedFeetTerm(model.skeleton, fps, w_height=0.0,
                           w_drift=0.5 / settings.foot_sigma_drift ** 2, planted=planted)


def track_windows(frames: np.ndarray, key_phases_of_dets: np.ndarray, periodic: bool
                  ) -> list[tuple[int, int]]:
    """Inclusive frame ranges ``(t_a, t_b)`` of the refinement windows (sorted detections)."""
    frames = np.sort(np.asarray(frames, int))
    if len(frames) < 2:
        return []
    if periodic:
        return [(int(a), int(b)) for a, b in zip(frames[:-1], frames[1:])]
    order = np.argsort(np.asarray(frames))
    ph = np.asarray(key_phases_of_dets, float)[order]
    out, start = [], 0
    for i in range(1, len(frames)):
        if ph[i] <= ph[i - 1]:
            if i - 1 > start:
                out.append((int(frames[start]), int(frames[i - 1])))
            start = i
    if len(frames) - 1 > start:
        out.append((int(frames[start]), int(frames[-1])))
    return out


def end_windows(frames: np.ndarray, valid: np.ndarray, min_frames: int = 5
                ) -> tuple[tuple[int, int] | None, tuple[int, int] | None]:
    """The extrapolated stretches before the first and after the last detection (walking).

    Returns ``(lead, trail)``: ``(first valid frame, first detection)`` and ``(last detection, last valid
    frame)``, each None when ``valid (T,)`` does not extend at least ``min_frames − 1`` frames past it.
    """
    frames = np.sort(np.asarray(frames, int))
    v = np.flatnonzero(np.asarray(valid, bool))
    if len(frames) < 2 or not len(v):
        return None, None
    lead = (int(v[0]), int(frames[0])) if frames[0] - v[0] + 1 >= min_frames else None
    trail = (int(frames[-1]), int(v[-1])) if v[-1] - frames[-1] + 1 >= min_frames else None
    return lead, trail


def build_objective(model, body, phase, alpha, root_xy, heading, cameras, frames, hist, space,
                    backgrounds, background_hist, settings: RefineSettings, periodic: bool,
                    feet=None) -> Objective:
    """Objective of one window from its frames' initial motion (arrays of length n); ``feet`` the
    window's foot term (callable on joints (n, B, 3)) or None."""
    P = WalkingParametrisation if periodic else GolfParametrisation
    par = P(phase, alpha, root_xy, heading)
    lik = PixelLikelihood(frames, hist, space, backgrounds=backgrounds, background_hist=background_hist,
                          sigma=settings.sigma, outlier=settings.outlier, stride=settings.stride)
    sw = settings.state_weight if settings.state_weight >= 0 else (0.0 if periodic else 1.0)
    return Objective(model, body, par, cameras, lik, lam=settings.lam if periodic else 0.0,
                     prior_weight=settings.prior_weight, state_weight=sw, feet=feet)


def refine_track(model, body, init: InitialMotion, windows: list[tuple[int, int]], cameras, frames,
                 hist, space, backgrounds, background_hist, settings: RefineSettings, options,
                 progress=None, fps: float | None = None,
                 ends: tuple | None = None) -> TrackRefinement:
    """Refine every window of a track.

    Parameters
    ----------
    model, body
        Motion model and body model.
    init : InitialMotion
        Per-frame initialisation (T frames).
    windows : list of (t_a, t_b)
        From :func:`track_windows`.
    cameras : list of Camera, length T
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    hist, space, background_hist
        Appearance artefact fields.
    backgrounds : ndarray of shape (T, H, W, 3) uint8, or None (no background model)
    settings : RefineSettings
    options : NelderMeadOptions or ParticleOptions
        The optimiser and its options (:func:`~.optimize.refine`); a refiner stage's Params is both.
    progress : callable, optional
        Wraps the window iterable (e.g. ``ctx.progress``).
    fps : float, optional
        Frames per second of the video; needed when ``settings.foot_contact``.
    ends : (lead, trail), optional
        Walking: the extrapolated windows before the first and after the last detection
        (:func:`end_windows`; None entries skipped). They are refined after the windows between the
        detections, with the state they share with them held at its refined value, so that a few
        frames of extrapolated motion cannot pull the detections' windows; they come last in
        ``TrackRefinement.windows`` / ``results``.

    Returns
    -------
    TrackRefinement
    """
    periodic = bool(model.periodic)
    if settings.continuity not in ("average", "fixed", "none"):
        raise ValueError(f"refine_track: continuity must be 'average', 'fixed' or 'none', got "
                         f"{settings.continuity!r}")
    if settings.foot_contact and not (fps and fps > 0):
        raise ValueError("refine_track: the foot term needs the video's fps (pass fps=scene['fps'] or "
                         "settings.foot_contact=False)")
    from ..feet import FootContactTerm
    contacts, _ = foot_terms(model, init, fps, settings)
    allowed = ("phase", "init") if periodic else ("phase", "init", "mean", "all")
    if settings.foot_labels not in allowed:
        raise ValueError(f"refine_track: foot_labels must be one of {allowed} for "
                         f"{'walking' if periodic else 'golf'}, got {settings.foot_labels!r}")
    table = (phase_stance_table(contacts, init.phase, init.valid if init.valid.any() else
                                np.ones(len(init.phase), bool))
             if contacts is not None and settings.foot_labels == "phase" else None)
    phase, alpha = init.phase.copy(), init.alpha.copy()
    root_xy, heading = init.root_xy.copy(), init.heading.copy()

    def window_objective(sl: slice, feet) -> Objective:
        """The objective of the frames ``sl`` from their initial motion."""
        return build_objective(model, body, init.phase[sl], init.alpha[sl], init.root_xy[sl],
                               init.heading[sl], cameras[sl], frames[sl], hist, space,
                               None if backgrounds is None else backgrounds[sl], background_hist,
                               settings, periodic, feet=feet)

    traces, results, n_evals, t_start, t_end, objs, joins = [], [], 0, [], [], [], []
    rng = np.random.default_rng(settings.seed)
    it = windows if progress is None else progress(windows, total=len(windows), desc="refine")
    prev_end, prev_tb, prev_joints, prev_phase = None, None, None, None
    for k, (ta, tb) in enumerate(it):
        sl = slice(ta, tb + 1)
        joined = periodic and prev_end is not None and prev_tb == ta
        joins.append(joined)
        feet = None
        if settings.foot_contact:
            if periodic and table is not None:
                feet = PhaseFootTerm(model.skeleton, table, fps, settings.foot_sigma_height,
                                     settings.foot_sigma_speed,
                                     previous=(prev_joints, prev_phase) if joined else None)
            elif periodic:
                feet = FootContactTerm.from_sigmas(
                    model.skeleton, contacts.window(ta, tb + 1), fps,
                    sigma_height=settings.foot_sigma_height, sigma_speed=settings.foot_sigma_speed,
                    previous=(prev_joints, contacts.points[ta]) if joined else None)
            else:
                feet = golf_foot_term(model, init.alpha[sl], init.phase[sl], fps, settings)
        obj = window_objective(sl, feet)
        x0 = obj.param.x0.copy()
        m = obj.param.m
        free = np.ones(len(x0), bool)
        if joined:
            x0[1 + m:4 + m] = prev_end          # start where the previous window ended
            if settings.continuity == "fixed":
                free[1 + m:4 + m] = False       # ... and stay there: a continuous root path
        scale = obj.param.scale(model.eigenvalues)
        seed = int(rng.integers(2 ** 31))
        fun = FixedParameters(obj, x0, free)
        res = refine(fun, x0[free], scale=scale[free], seed=seed, options=options)
        res = dataclasses.replace(res, x=fun.expand(res.x))
        t_start.append(obj.terms(x0))
        t_end.append(obj.terms(res.x))
        mo = obj.param.decode(res.x)
        phase[sl], alpha[sl], root_xy[sl], heading[sl] = mo.phase, mo.alpha, mo.root_xy, mo.heading
        if periodic:
            prev_end, prev_tb = res.x[4 + m:7 + m].copy(), tb
            prev_phase = float(mo.phase[-1])
            prev_joints = model_joints(model, mo.phase[-1:], mo.alpha[-1:], mo.root_xy[-1:],
                                       mo.heading[-1:])[0]
        traces.append(res.trace)
        results.append(res)
        objs.append(obj)
        n_evals += res.nfev
        log.info("window %d (%d..%d): L %.1f -> %.1f in %d evaluations", k, ta, tb, res.trace[0],
                 res.fun, res.nfev)
    if periodic and settings.continuity == "average" and any(joins):
        xs = [r.x.copy() for r in results]
        for k in range(1, len(xs)):
            if joins[k]:
                m = objs[k].param.m
                mean = 0.5 * (xs[k - 1][4 + m:7 + m] + xs[k][1 + m:4 + m])
                xs[k - 1][4 + m:7 + m] = mean
                xs[k][1 + m:4 + m] = mean
        for k, ((ta, tb), obj) in enumerate(zip(windows, objs)):
            sl = slice(ta, tb + 1)
            mo = obj.param.decode(xs[k])
            phase[sl], alpha[sl], root_xy[sl], heading[sl] = mo.phase, mo.alpha, mo.root_xy, mo.heading
            t_end[k] = obj.terms(xs[k])
            results[k] = dataclasses.replace(results[k], x=xs[k], fun=float(sum(t_end[k].values())))
    windows = list(windows)
    if periodic and ends is not None and results:
        first_x, last_x = results[0].x.copy(), results[len(windows) - 1].x.copy()
        for lead, win in ((True, ends[0]), (False, ends[1])):
            if win is None:
                continue
            ta, tb = win
            sl = slice(ta, tb + 1)
            feet = None
            if settings.foot_contact and table is not None:
                feet = PhaseFootTerm(model.skeleton, table, fps, settings.foot_sigma_height,
                                     settings.foot_sigma_speed, previous=None)
            obj = window_objective(sl, feet)
            x0 = obj.param.x0.copy()
            m = obj.param.m
            free = np.ones(len(x0), bool)
            shared = slice(4 + m, 7 + m) if lead else slice(1 + m, 4 + m)
            x0[shared] = first_x[1 + m:4 + m] if lead else last_x[4 + m:7 + m]
            free[shared] = False
            scale = obj.param.scale(model.eigenvalues)
            fun = FixedParameters(obj, x0, free)
            res = refine(fun, x0[free], scale=scale[free], seed=int(rng.integers(2 ** 31)),
                         options=options)
            res = dataclasses.replace(res, x=fun.expand(res.x))
            t_start.append(obj.terms(x0))
            t_end.append(obj.terms(res.x))
            mo = obj.param.decode(res.x)
            inner = slice(ta, tb) if lead else slice(ta + 1, tb + 1)    # the detection's frame stays
            k0 = 0 if lead else 1
            n_in = inner.stop - inner.start
            phase[inner] = mo.phase[k0:k0 + n_in]
            alpha[inner] = mo.alpha[k0:k0 + n_in]
            root_xy[inner] = mo.root_xy[k0:k0 + n_in]
            heading[inner] = mo.heading[k0:k0 + n_in]
            traces.append(res.trace)
            results.append(res)
            n_evals += res.nfev
            windows.append((int(ta), int(tb)))
            log.info("end window (%d..%d): L %.1f -> %.1f in %d evaluations", ta, tb, res.trace[0], res.fun,
                     res.nfev)
    trace = np.concatenate(traces) if traces else np.zeros(0)
    return TrackRefinement(phase=phase, alpha=alpha, root_xy=root_xy, heading=heading, trace=trace,
                           n_evals=n_evals, results=results, windows=windows,
                           terms_start=t_start, terms_end=t_end)
