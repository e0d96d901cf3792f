"""Refine a whole track window by window (step 9 of DESIGN.md).

Walking: one window per pair of consecutive retained detections, frames ``t_a..t_b`` inclusive,
refined in time order; window k+1 starts from the refined end state of window k, and a frame shared
by two windows keeps the later window's value. Golf: one window per swing (consecutive detections
with increasing key phase), from its first to its last detection.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from .initialize import InitialMotion
from .likelihood import PixelLikelihood
from .objective import Objective
from .optimize import RefineResult, refine
from .parametrisation import GolfParametrisation, WalkingParametrisation

__all__ = ["RefineSettings", "TrackRefinement", "track_windows", "refine_track", "build_objective"]

log = logging.getLogger(__name__)


@dataclass
class RefineSettings:
    """Settings shared by the refiners (see docs/refine.md for the defaults' reasons)."""

    method: str = "particle"
    lam: float = 10.0               # λ of Eq. 16, per frame per rad^2
    prior_weight: float = 1.0       # weight of Eq. 7
    state_weight: float = -1.0      # root-state term; < 0: 0 for walking, 1 for golf (docs/refine.md)
    stride: int = 2                 # keep one pixel in stride x stride
    sigma: float = 12.0             # background Gaussian, levels
    outlier: float = 0.05           # uniform outlier weight of the background model
    seed: int = 0
    scale: dict = field(default_factory=dict)     # per-group steps for Parametrisation.scale
    options: dict = field(default_factory=dict)   # method options (refine(**options))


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


def build_objective(model, body, phase, alpha, root_xy, heading, cameras, frames, hist, space,
                    backgrounds, background_hist, settings: RefineSettings, periodic: bool
                    ) -> Objective:
    """Objective of one window from its frames' initial motion (arrays of length n)."""
    P = WalkingParametrisation if periodic else GolfParametrisation
    par = P(phase, alpha, root_xy, heading)
    lik = PixelLikelihood(frames, hist, space, backgrounds=backgrounds, background_hist=background_hist,
                          sigma=settings.sigma, outlier=settings.outlier, stride=settings.stride)
    sw = settings.state_weight if settings.state_weight >= 0 else (0.0 if periodic else 1.0)
    return Objective(model, body, par, cameras, lik, lam=settings.lam if periodic else 0.0,
                     prior_weight=settings.prior_weight, state_weight=sw)


def refine_track(model, body, init: InitialMotion, windows: list[tuple[int, int]], cameras, frames,
                 hist, space, backgrounds, background_hist, settings: RefineSettings,
                 progress=None) -> TrackRefinement:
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
    progress : callable, optional
        Wraps the window iterable (e.g. ``ctx.progress``).

    Returns
    -------
    TrackRefinement
    """
    periodic = bool(model.periodic)
    phase, alpha = init.phase.copy(), init.alpha.copy()
    root_xy, heading = init.root_xy.copy(), init.heading.copy()
    traces, results, n_evals = [], [], 0
    rng = np.random.default_rng(settings.seed)
    it = windows if progress is None else progress(windows, total=len(windows), desc="refine")
    prev_end, prev_tb = None, None
    for k, (ta, tb) in enumerate(it):
        sl = slice(ta, tb + 1)
        obj = build_objective(model, body, init.phase[sl], init.alpha[sl], init.root_xy[sl],
                              init.heading[sl], cameras[sl], frames[sl], hist, space,
                              None if backgrounds is None else backgrounds[sl], background_hist,
                              settings, periodic)
        x0 = obj.param.x0.copy()
        m = obj.param.m
        if periodic and prev_end is not None and prev_tb == ta:
            x0[1 + m:4 + m] = prev_end          # start where the previous window ended
        scale = obj.param.scale(model.eigenvalues, **settings.scale)
        seed = int(rng.integers(2 ** 31))
        res = refine(obj, x0, method=settings.method, scale=scale, seed=seed, **settings.options)
        mo = obj.param.decode(res.x)
        phase[sl], alpha[sl], root_xy[sl], heading[sl] = mo.phase, mo.alpha, mo.root_xy, mo.heading
        if periodic:
            prev_end, prev_tb = res.x[4 + m:7 + m].copy(), tb
        traces.append(res.trace)
        results.append(res)
        n_evals += res.n_evals
        log.info("window %d (%d..%d): L %.1f -> %.1f in %d evaluations", k, ta, tb, res.trace[0],
                 res.fun, res.n_evals)
    trace = np.concatenate(traces) if traces else np.zeros(0)
    return TrackRefinement(phase=phase, alpha=alpha, root_xy=root_xy, heading=heading, trace=trace,
                           n_evals=n_evals, results=results, windows=list(windows))
