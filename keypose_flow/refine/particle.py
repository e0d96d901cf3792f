"""Annealed particle search (after Deutscher et al., 2000) for the refiner.

Particles are thrown around the initialisation with a Gaussian of standard deviation ``spread *
scale``. At every annealing layer they are evaluated, weighted by ``exp(-beta (f - f_min))`` with
``beta`` chosen so that the effective number of particles is ``survival * N`` (a sharper weighting at
every layer), re-sampled systematically, and diffused with a Gaussian shaped like the weighted
population (its correlations, shrunk half-way to independence, and per parameter its spread clipped
to [0.1, 1] times a schedule that starts at ``spread * scale`` and shrinks by ``decay`` per layer). The
initialisation itself is always particle 0 of the first layer, so the result is never worse than it.

Every layer is evaluated in one call of the objective's population evaluation when it has one
(``values``, :func:`.population.evaluate_many`: the refiner's objective renders a whole layer at once),
else particle by particle. With ``n_jobs != 1`` the layer is split over joblib workers instead: it pays
only when one evaluation costs well above the cost of shipping the objective to the workers (tens of
milliseconds); the refiner's default is one job (see docs/refine.md for the measurement).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import param
from .population import evaluate_many
from .result import CONVERGED, NONFINITE, CountingObjective, RefineResult

__all__ = ["ParticleOptions", "annealed_particles", "beta_for_survival", "systematic_resample"]


@dataclass
class ParticleOptions:
    """Options of :func:`annealed_particles` (the ``refiner/particle`` stage's own parameters)."""

    n_particles: int = param(60, "particles per annealing layer")
    n_layers: int = param(10, "annealing layers (evaluations per window = particles x layers)")
    spread: float = param(2.0, "initial diffusion in units of the parameters' typical steps")
    decay: float = param(0.7, "diffusion multiplier from one layer to the next")
    survival: float = param(0.5, "target fraction of effective particles after each re-weighting")
    n_jobs: int = param(1, "joblib workers over particles (pays only for slow evaluations)")


def beta_for_survival(f: np.ndarray, survival: float) -> float:
    """Inverse temperature giving an effective sample size of ``survival * N``.

    Parameters
    ----------
    f : ndarray of shape (N,)
        Objective values (``+inf`` allowed: weight 0).
    survival : float
        Target ESS / N in (0, 1).

    Returns
    -------
    float
        ``beta >= 0`` such that ``(sum w)^2 / (N sum w^2) ~= survival``, ``w = exp(-beta (f - min f))``.
    """
    ok = np.isfinite(f)
    if ok.sum() <= 1:
        return 0.0
    d = f[ok] - f[ok].min()
    n = len(f)

    def ess(beta):
        w = np.exp(-beta * d)
        return (w.sum() ** 2) / (n * (w * w).sum())

    if ess(0.0) <= survival:
        return 0.0
    spread = np.median(d[d > 0]) if np.any(d > 0) else 1.0
    lo, hi = 0.0, 1.0 / max(spread, 1e-12)
    while ess(hi) > survival and hi < 1e12:
        hi *= 4.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if ess(mid) > survival:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices (N,) drawn with probabilities ``weights / sum(weights)`` by systematic resampling."""
    w = np.asarray(weights, float)
    n = len(w)
    c = np.cumsum(w / w.sum())
    c[-1] = 1.0
    u = (rng.random() + np.arange(n)) / n
    return np.searchsorted(c, u, side="left")


def _eval_chunk(fun, X):
    return [float(f) for f in evaluate_many(fun, X)]


def annealed_particles(fun, x0: np.ndarray, scale: np.ndarray, options: ParticleOptions | None = None,
                       seed=0) -> RefineResult:
    """Minimise ``fun`` by annealed particles.

    Parameters
    ----------
    fun : callable
        ``f(x (d,)) -> float``; with a ``values(X (N, d)) -> (N,)`` method, each layer is one call.
    x0 : ndarray of shape (d,)
        Initialisation (particle 0 of the first layer).
    scale : ndarray of shape (d,)
        Per-parameter step size.
    options : ParticleOptions, optional
        Any object with its fields (a stage's ``Params`` that subclasses it): ``n_particles`` N >= 2,
        ``n_layers`` >= 1 (evaluations = N * n_layers), ``spread`` > 0 in units of ``scale``, ``decay``
        in (0, 1], ``survival`` in (0, 1), ``n_jobs`` joblib workers (1: in-process).
    seed : int or numpy.random.Generator

    Returns
    -------
    RefineResult
        Best particle ever evaluated; ``status`` :data:`~.result.CONVERGED` after the fixed budget
        (particles x layers), :data:`~.result.NONFINITE` (``success`` False) when every value was
        non-finite.
    """
    o = options if options is not None else ParticleOptions()
    n_particles, n_layers, spread, decay = int(o.n_particles), int(o.n_layers), float(o.spread), float(o.decay)
    survival, n_jobs = float(o.survival), int(o.n_jobs)
    if n_particles < 2 or n_layers < 1 or not 0 < decay <= 1 or not 0 < survival < 1 or spread <= 0:
        raise ValueError("annealed_particles: need n_particles >= 2, n_layers >= 1, 0 < decay <= 1, "
                         f"0 < survival < 1, spread > 0; got {n_particles}, {n_layers}, {decay}, "
                         f"{survival}, {spread}")
    rng = np.random.default_rng(seed)
    counted = CountingObjective(fun)
    x0 = np.asarray(x0, float)
    d = len(x0)
    X = x0 + rng.normal(size=(n_particles, d)) * (spread * scale)
    X[0] = x0
    parallel = None
    if n_jobs != 1:
        from joblib import Parallel
        parallel = Parallel(n_jobs=n_jobs, backend="loky")
    sigma = spread
    for layer in range(n_layers):
        if parallel is None:
            F = np.array([counted.record(x, f) for x, f in zip(X, evaluate_many(fun, X))])
        else:
            from joblib import delayed
            chunks = np.array_split(np.arange(n_particles), max(1, abs(int(n_jobs))))
            vals = parallel(delayed(_eval_chunk)(fun, X[c]) for c in chunks if len(c))
            F = np.array([counted.record(x, f) for x, f in zip(X, np.concatenate(vals))])
        if layer == n_layers - 1:
            break
        beta = beta_for_survival(F, survival)
        w = np.where(np.isfinite(F), np.exp(-beta * (F - np.min(F[np.isfinite(F)], initial=0.0))), 0.0) \
            if np.isfinite(F).any() else np.ones(n_particles)
        idx = systematic_resample(w, rng)
        sigma *= decay
        # diffusion: Gaussian with the weighted covariance of the population (Deutscher's
        # covariance-proportional noise: follows correlated valleys), its per-parameter standard
        # deviations bounded between a tenth of and the scheduled step
        wn = w / w.sum()
        mean = wn @ X
        D = X - mean
        C = (D * wn[:, None]).T @ D
        sd = np.sqrt(np.maximum(np.diag(C), 1e-300))
        target = np.clip(sd, 0.1 * sigma * scale, sigma * scale)
        corr = C / np.outer(sd, sd)
        corr = 0.5 * corr + 0.5 * np.eye(d)           # shrink towards independence
        try:
            L = np.linalg.cholesky(corr)
        except np.linalg.LinAlgError:
            L = np.eye(d)
        X = X[idx] + (rng.normal(size=(n_particles, d)) @ L.T) * target
        X[0] = counted.best_x          # elitism: keep the best point in the population
    ok = bool(np.isfinite(counted.best_f))
    msg = (f"{n_layers} annealing layers of {n_particles} particles" if ok
           else "every objective value was non-finite")
    return RefineResult(x=np.array(counted.best_x), fun=float(counted.best_f), success=ok,
                        status=CONVERGED if ok else NONFINITE, message=msg, nfev=len(counted.values),
                        nit=n_layers, budget=n_particles * n_layers, method="particle", trace=counted.trace)
