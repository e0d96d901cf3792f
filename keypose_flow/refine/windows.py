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

With ``foot_contact`` (default) each window's objective gets a foot term
(:class:`keypose_flow.feet.WindowFootTerms`, where the foot code lives). Golf: one window per swing
(consecutive detections with increasing key phase), from its first to its last detection.

Walking tracks then refine their extrapolated ends (:func:`end_windows`), each with the state it shares
with the detections' windows held at its refined value.
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from ..feet import WindowFootTerms
from ..params import param
from .edges import EdgeMaps, EdgeSettings
from .initialize import InitialMotion
from .likelihood import PixelLikelihood
from .objective import Objective, model_joints
from .optimize import RefineResult, refine
from .parametrisation import GolfParametrisation, WalkingParametrisation
from .population import evaluate_many

__all__ = ["RefineSettings", "TrackData", "TrackRefinement", "track_windows", "end_windows", "refine_track",
           "build_objective", "FixedParameters"]

log = logging.getLogger(__name__)


@dataclass
class RefineSettings(EdgeSettings):
    """The objective's and the windows' settings, shared by the refiners (their stages' parameters;
    docs/refine.md gives the reasons for the defaults; the edge term's are :class:`~.edges.EdgeSettings`)."""

    lam: float = param(10.0, "λ of Eq. 16: weight of the squared facing-vs-moving angle, per frame per rad^2")
    prior_weight: float = param(1.0, "weight of the α prior of Eq. 7")
    state_weight: float = param(-1.0, "weight of the root states' pull towards the detections; -1: 0 for "
                                      "walking, 1 for golf")
    heading_sigma: float = param(0.0, "walking, with state_weight -1: standard deviation (radians) of a "
                                      "heading-only state term seen head-on: each window's end headings pulled "
                                      "towards the initialisation's (the detections' hip-line headings), the "
                                      "root positions free, the standard deviation divided by |cos| of the "
                                      "angle between the direction of travel and the line of sight (a side "
                                      "view: off); the chain choice screens without it; 0: off "
                                      "(docs/refine.md, 'Heading')", low=0)
    end_heading_sigma: float = param(0.0, "walking, with state_weight -1: standard deviation (radians) seen "
                                          "head-on of the far end's heading of an extrapolated end window around "
                                          "the initialisation's (the end detection's heading held), divided like "
                                          "heading_sigma by |cos| of the angle of view: nothing but the images "
                                          "holds that end, whose path and heading otherwise turn together at no "
                                          "cost; 0: off (docs/refine.md, 'Heading')", low=0)
    stride: int = param(2, "keep one pixel in stride x stride in the likelihood (labels rendered at 1/stride)")
    image_every: int = param(1, "the refiner's objective renders and scores the image terms on every k-th frame "
                                "of a window (and its last), their sums scaled to the window; 1: every frame. "
                                "The chain choice's screenings keep every frame (their margins are calibrated "
                                "so): k speeds the kept chain's refinement (keypose_flow.refine.objective."
                                "image_frames; off by default: docs/notes/2026-12-18f-objective.md)", low=1)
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
    depth_sigma: float = param(0.08, "depth anchor: standard deviation of the root along each frame's line of "
                               "sight around the poses the ground contact placed (placement/*), metres; 0: off "
                               "(keypose_flow.feet.DepthAnchorTerm)", low=0)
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


@dataclass
class TrackData:
    """What a track's refinement reads besides its initial motion (per-frame lists cover T frames).

    Attributes
    ----------
    model : MotionModel
    body : BodyModel
    cameras : list of Camera, length T
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    hist : ndarray of shape (P, b, b, b)
        Part colour histograms (the ``appearance`` artefact), with ``space`` and ``background_hist``.
    space : str
    backgrounds : ndarray of shape (T, H, W, 3) uint8, or None (no background model)
    background_hist : ndarray of shape (b, b, b)
    fps : float, optional
        Frames per second; needed by the foot term.
    body_scale : float
        The person's size / the standard body's (the initial ``Poses.body_scale``); 1.0: standard.
    depth_uncertainty : ndarray of shape (T,), optional
        The initial poses were placed by the ground contact (``placement/*``, its ``placement_sigma``,
        metres, inf: not placed): the refiner holds their depth (``RefineSettings.depth_sigma``).
    """

    model: object
    body: object
    cameras: list
    frames: np.ndarray
    hist: np.ndarray
    space: str
    backgrounds: np.ndarray | None
    background_hist: np.ndarray
    fps: float | None = None
    body_scale: float = 1.0
    depth_uncertainty: np.ndarray | None = None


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

    def values(self, Z: np.ndarray) -> np.ndarray:
        """Values (N,) at many free-parameter vectors ``Z (N, n_free)``: one population call of the
        objective (:func:`~.population.evaluate_many`)."""
        Z = np.atleast_2d(np.asarray(Z, float))
        X = np.repeat(self.x_full[None], len(Z), axis=0)
        X[:, self.free] = Z
        return evaluate_many(self.fun, X)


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


def build_objective(data: TrackData, init: InitialMotion, window: tuple[int, int], settings: RefineSettings,
                    feet=None, end: bool = False) -> Objective:
    """Objective of the frames ``window = (t_a, t_b)`` (inclusive) from their initial motion.

    Parameters
    ----------
    data : TrackData
    init : InitialMotion
        (or anything with per-frame ``phase``, ``alpha``, ``root_xy``, ``heading`` over T frames).
    window : (t_a, t_b)
    settings : RefineSettings
    feet : callable, optional
        The window's foot term (on joints (n, B, 3)), or None.
    end : bool
        An extrapolated end window (walking): its heading-only state term is ``end_heading_sigma``'s.
    """
    sl = slice(window[0], window[1] + 1)
    periodic = bool(data.model.periodic)
    P = WalkingParametrisation if periodic else GolfParametrisation
    par = P(init.phase[sl], init.alpha[sl], init.root_xy[sl], init.heading[sl], body_scale=data.body_scale)
    lik = PixelLikelihood(data.frames[sl], data.hist, data.space,
                          backgrounds=None if data.backgrounds is None else data.backgrounds[sl],
                          background_hist=data.background_hist, sigma=settings.sigma, outlier=settings.outlier,
                          stride=settings.stride)
    sw = settings.state_weight if settings.state_weight >= 0 else (0.0 if periodic else 1.0)
    sigma = None
    if periodic and settings.state_weight < 0:
        # the heading-only state terms (docs/refine.md, 'Heading'), the root positions free. Detection windows:
        # seen from the front or the back the pixel likelihood turns the body 20-40 deg within a window while
        # its path stays right, and the detections' headings (1-8 deg off) are the better measurement; seen
        # from the side the image's is (there the pull made the heading worse), so the pull's weight falls as
        # cos^2 of the angle between the facing and the line of sight. End windows: nothing but the images
        # holds the far end, where the walker keeps the end detection's heading within a cycle's turn; the
        # same weight (a side view sees the path turn, a front or back view does not)
        h_sigma = float(getattr(settings, "end_heading_sigma" if end else "heading_sigma", 0.0))
        cos_view = _head_on(data.cameras, init.root_xy, init.heading, window)
        if h_sigma > 0 and cos_view > 1e-3:
            sw, sigma = 1.0, {"position": np.inf, "heading": h_sigma / cos_view}
    edges = (EdgeMaps(data.frames[sl], settings.stride, settings,
                      None if data.backgrounds is None else data.backgrounds[sl])
             if settings.edge_weight > 0 else None)
    return Objective(data.model, data.body, par, data.cameras[sl], lik, lam=settings.lam if periodic else 0.0,
                     prior_weight=settings.prior_weight, state_weight=sw, state_sigma=sigma, feet=feet, edges=edges,
                     edge_weight=settings.edge_weight, seam_radius=settings.seam_radius,
                     image_every=getattr(settings, "image_every", 1))


def _head_on(cameras, root_xy: np.ndarray, heading: np.ndarray, window: tuple[int, int]) -> float:
    """|cos| of the angle between a window's facing and its line of sight at the window's middle frame (1:
    walking towards or away from the camera, 0: seen from the side).

    Parameters
    ----------
    cameras : list of Camera, length T
        ``center (3,)`` world metres.
    root_xy : ndarray of shape (T, 2)
        Ground positions, metres.
    heading : ndarray of shape (T,)
        Radians.
    window : (t_a, t_b)
        Inclusive frames.
    """
    t = (int(window[0]) + int(window[1])) // 2
    sight = np.asarray(root_xy[t], float) - np.asarray(cameras[t].center, float)[:2]
    d = float(np.hypot(*sight))
    if not np.isfinite(d) or d < 1e-6 or not np.isfinite(heading[t]):
        return 0.0
    return abs(float(np.cos(heading[t] - np.arctan2(sight[1], sight[0]))))


@dataclass
class _Window:
    """One refined window: its frames, objective and result."""

    ta: int
    tb: int
    obj: Objective
    res: RefineResult


class _TrackRefiner:
    """The state of one track's refinement: the per-frame motion being written, the record, the rng."""

    def __init__(self, data: TrackData, init: InitialMotion, settings: RefineSettings, options):
        self.data, self.init, self.settings, self.options = data, init, settings, options
        self.periodic = bool(data.model.periodic)
        self.feet = WindowFootTerms(data.model, init, data.fps, settings, data.body_scale,
                                    np.array([c.center for c in data.cameras]), data.depth_uncertainty)
        self.phase, self.alpha = init.phase.copy(), init.alpha.copy()
        self.root_xy, self.heading = init.root_xy.copy(), init.heading.copy()
        self.rng = np.random.default_rng(settings.seed)
        self.done: list[_Window] = []
        self.terms_start: list[dict] = []
        self.terms_end: list[dict] = []

    def refine_window(self, ta: int, tb: int, feet, hold: tuple | None = None, fixed: bool = False,
                      end: bool = False) -> _Window:
        """Refine the frames ``ta..tb``; ``hold = (slice, values)`` starts those parameters at ``values``
        (and keeps them there when ``fixed``); ``end``: an extrapolated end window."""
        obj = build_objective(self.data, self.init, (ta, tb), self.settings, feet=feet, end=end)
        x0 = obj.param.x0.copy()
        free = np.ones(len(x0), bool)
        if hold is not None:
            x0[hold[0]] = hold[1]
            if fixed:
                free[hold[0]] = False
        scale = obj.param.scale(self.data.model.eigenvalues)
        fun = FixedParameters(obj, x0, free)
        res = refine(fun, x0[free], scale=scale[free], seed=int(self.rng.integers(2 ** 31)), options=self.options)
        res = dataclasses.replace(res, x=fun.expand(res.x))
        self.terms_start.append(obj.terms(x0))
        self.terms_end.append(obj.terms(res.x))
        w = _Window(int(ta), int(tb), obj, res)
        self.done.append(w)
        return w

    def write(self, w: _Window, x: np.ndarray, frames: slice | None = None) -> None:
        """Decode ``x`` into the per-frame motion of ``frames`` (default: the whole window)."""
        mo = w.obj.param.decode(x)
        frames = slice(w.ta, w.tb + 1) if frames is None else frames
        k0 = frames.start - w.ta
        k = slice(k0, k0 + frames.stop - frames.start)
        self.phase[frames], self.alpha[frames] = mo.phase[k], mo.alpha[k]
        self.root_xy[frames], self.heading[frames] = mo.root_xy[k], mo.heading[k]

    def detection_windows(self, windows, progress=None) -> None:
        """Refine the windows between detections in time order (walking: each joined to the previous)."""
        it = windows if progress is None else progress(windows, total=len(windows), desc="refine")
        prev = None                                    # walking: the previous window, if it ends at ta
        for k, (ta, tb) in enumerate(it):
            joined = self.periodic and prev is not None and prev.tb == ta
            hold = previous = None
            if joined:
                L = prev.obj.param.layout
                hold = (L.start, prev.res.x[L.end].copy())     # start where the previous window ended
                mo = prev.obj.param.decode(prev.res.x)
                previous = (model_joints(self.data.model, mo.phase[-1:], mo.alpha[-1:], mo.root_xy[-1:],
                                         mo.heading[-1:], mo.body_scale)[0], float(mo.phase[-1]))
            w = self.refine_window(ta, tb, self.feet.window(ta, tb, previous), hold,
                                   fixed=self.settings.continuity == "fixed")
            self.write(w, w.res.x)
            prev = w if self.periodic else None
            log.info("window %d (%d..%d): L %.1f -> %.1f in %d evaluations", k, ta, tb, w.res.trace[0],
                     w.res.fun, w.res.nfev)

    def average_joins(self) -> None:
        """``continuity: average``: the two estimates of each shared state become their mean in both
        windows, which are decoded again."""
        ws = list(self.done)
        xs = [w.res.x.copy() for w in ws]
        joined = [k for k in range(1, len(ws)) if ws[k - 1].tb == ws[k].ta]
        if not joined:
            return
        for k in joined:
            L = ws[k].obj.param.layout
            mean = 0.5 * (xs[k - 1][L.end] + xs[k][L.start])
            xs[k - 1][L.end] = mean
            xs[k][L.start] = mean
        for k, w in enumerate(ws):
            self.write(w, xs[k])
            self.terms_end[k] = w.obj.terms(xs[k])
            w.res = dataclasses.replace(w.res, x=xs[k], fun=float(sum(self.terms_end[k].values())))

    def end_window(self, win: tuple[int, int], lead: bool, neighbour: _Window) -> None:
        """Refine an extrapolated end window with the state it shares with ``neighbour`` held; the
        detection's frame keeps the neighbour's value."""
        ta, tb = win
        L = neighbour.obj.param.layout
        shared = neighbour.res.x[L.start] if lead else neighbour.res.x[L.end]
        hold = (L.end if lead else L.start, shared.copy())
        w = self.refine_window(ta, tb, self.feet.end_window(ta, tb), hold, fixed=True, end=True)
        self.write(w, w.res.x, slice(ta, tb) if lead else slice(ta + 1, tb + 1))
        log.info("end window (%d..%d): L %.1f -> %.1f in %d evaluations", ta, tb, w.res.trace[0], w.res.fun,
                 w.res.nfev)

    def result(self) -> TrackRefinement:
        res = [w.res for w in self.done]
        trace = np.concatenate([r.trace for r in res]) if res else np.zeros(0)
        return TrackRefinement(phase=self.phase, alpha=self.alpha, root_xy=self.root_xy, heading=self.heading,
                               trace=trace, n_evals=int(sum(r.nfev for r in res)), results=res,
                               windows=[(w.ta, w.tb) for w in self.done], terms_start=self.terms_start,
                               terms_end=self.terms_end)


def refine_track(data: TrackData, init: InitialMotion, windows: list[tuple[int, int]], settings: RefineSettings,
                 options, progress=None, ends: tuple | None = None) -> TrackRefinement:
    """Refine every window of a track.

    Parameters
    ----------
    data : TrackData
        Models, cameras, frames, appearance and backgrounds of the T frames.
    init : InitialMotion
        Per-frame initialisation (T frames).
    windows : list of (t_a, t_b)
        From :func:`track_windows`.
    settings : RefineSettings
    options : NelderMeadOptions or ParticleOptions
        The optimiser and its options (:func:`~.optimize.refine`); a refiner stage's Params is both.
    progress : callable, optional
        Wraps the window iterable (e.g. ``ctx.progress``).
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
    if settings.continuity not in ("average", "fixed", "none"):
        raise ValueError(f"refine_track: continuity must be 'average', 'fixed' or 'none', got "
                         f"{settings.continuity!r}")
    run = _TrackRefiner(data, init, settings, options)
    run.detection_windows(windows, progress)
    if run.periodic and settings.continuity == "average":
        run.average_joins()
    if run.periodic and ends is not None and run.done:
        first, last = run.done[0], run.done[-1]
        for lead, win in ((True, ends[0]), (False, ends[1])):
            if win is not None:
                run.end_window(win, lead, first if lead else last)
    return run.result()
