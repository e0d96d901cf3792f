"""One front door for the refiners, in the manner of ``scipy.optimize.minimize``.

>>> import numpy as np
>>> f = lambda x: float(((x - 3.0) ** 2).sum())
>>> r = refine(f, np.zeros(2), method="nelder_mead", scale=np.ones(2))
>>> bool(np.allclose(r.x, 3.0, atol=1e-3)), r.n_evals == len(r.trace)
(True, True)

``method="particle"``: annealed particles thrown around the initialisation (:mod:`.particle`);
``method="nelder_mead"``: scipy's Nelder-Mead simplex started from ``x0`` and ``x0 + scale_i e_i``.
Both return a :class:`RefineResult` with the objective value of every evaluation in order (``trace``);
both are deterministic for a given seed. Non-finite objective values count as ``+inf``.
"""
from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.optimize import minimize

__all__ = ["RefineResult", "refine", "METHODS", "CountingObjective"]

log = logging.getLogger(__name__)


@dataclass
class RefineResult:
    """Outcome of :func:`refine`.

    Attributes
    ----------
    x : ndarray of shape (d,)
        Best parameters found.
    fun : float
        Objective at ``x``.
    success : bool
        False when the method failed numerically (every value non-finite, or the simplex did not
        converge within its budget); ``x`` is then still the best point seen.
    message : str
    n_evals : int
        Objective evaluations spent.
    trace : ndarray of shape (n_evals,)
        Objective value of every evaluation, in order.
    """

    x: np.ndarray
    fun: float
    success: bool
    message: str
    n_evals: int
    trace: np.ndarray = field(repr=False)

    def __bool__(self) -> bool:
        return bool(self.success)


class CountingObjective:
    """Wraps an objective: counts evaluations, records values, keeps the best point.

    Non-finite values are recorded and returned as ``+inf``.
    """

    def __init__(self, fun: Callable[[np.ndarray], float]):
        self.fun = fun
        self.values: list[float] = []
        self.best_x: np.ndarray | None = None
        self.best_f = np.inf

    def record(self, x: np.ndarray, f: float) -> float:
        f = float(f)
        if not np.isfinite(f):
            f = np.inf
        self.values.append(f)
        if f < self.best_f or self.best_x is None:
            self.best_f, self.best_x = f, np.array(x, float)
        return f

    def __call__(self, x: np.ndarray) -> float:
        return self.record(x, self.fun(np.asarray(x, float)))

    @property
    def trace(self) -> np.ndarray:
        return np.asarray(self.values, float)


def _nelder_mead(fun, x0, scale, maxfev: int = 400, xatol: float = 1e-4, fatol: float = 1e-6,
                 adaptive: bool = False, seed: Any = None) -> RefineResult:
    """Nelder-Mead through scipy, with the initial simplex ``x0``, ``x0 + scale_i e_i``."""
    counted = CountingObjective(fun)
    d = len(x0)
    simplex = np.vstack([x0, x0 + np.diag(scale)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = minimize(counted, x0, method="Nelder-Mead",
                       options=dict(maxfev=int(maxfev), xatol=xatol, fatol=fatol,
                                    initial_simplex=simplex, adaptive=adaptive or d > 6))
    ok = bool(res.success) and np.isfinite(counted.best_f)
    return RefineResult(x=np.array(counted.best_x), fun=float(counted.best_f), success=ok,
                        message=str(res.message), n_evals=len(counted.values), trace=counted.trace)


def _particle(fun, x0, scale, seed: Any = 0, **options) -> RefineResult:
    from .particle import annealed_particles
    return annealed_particles(fun, x0, scale, seed=seed, **options)


METHODS: dict[str, Callable[..., RefineResult]] = {"particle": _particle, "nelder_mead": _nelder_mead}
_OPTIONS = {"particle": {"n_particles", "n_layers", "spread", "decay", "survival", "n_jobs"},
            "nelder_mead": {"maxfev", "xatol", "fatol", "adaptive"}}


def refine(objective: Callable[[np.ndarray], float], x0: np.ndarray, method: str = "particle",
           scale: np.ndarray | float | None = None, seed: Any = 0, **options: Any) -> RefineResult:
    """Minimise ``objective`` starting from ``x0``.

    Parameters
    ----------
    objective : callable
        ``f(x (d,)) -> float``. For ``n_jobs > 1`` with the particle method it must pickle.
    x0 : ndarray of shape (d,)
        Initial parameters (the initialisation); always evaluated.
    method : {"particle", "nelder_mead"}
    scale : float or ndarray of shape (d,), optional
        Typical size of a useful step per parameter (particle spread, initial simplex edge).
        Default 0.1 * max(|x0|, 1).
    seed : int or numpy.random.Generator
        Randomness of the particle method (Nelder-Mead is deterministic and ignores it).
    **options
        Method options: particle — ``n_particles``, ``n_layers``, ``spread``, ``decay``,
        ``survival``, ``n_jobs``; nelder_mead — ``maxfev``, ``xatol``, ``fatol``, ``adaptive``.
        Unknown options raise.

    Returns
    -------
    RefineResult
    """
    if method not in METHODS:
        raise ValueError(f"refine: unknown method {method!r}; known methods: {sorted(METHODS)}")
    x0 = np.asarray(x0, float).ravel()
    if x0.size == 0 or not np.all(np.isfinite(x0)):
        raise ValueError(f"refine: x0 must be a non-empty finite vector, got {x0}")
    if scale is None:
        scale = 0.1 * np.maximum(np.abs(x0), 1.0)
    scale = np.broadcast_to(np.asarray(scale, float), x0.shape).copy()
    if np.any(scale <= 0) or not np.all(np.isfinite(scale)):
        raise ValueError(f"refine: scale must be positive and finite, got {scale}")
    known = _OPTIONS[method]
    unknown = set(options) - known
    if unknown:
        raise TypeError(f"refine: unknown options {sorted(unknown)} for method {method!r}; "
                        f"known: {sorted(known)}")
    res = METHODS[method](objective, x0, scale, seed=seed, **options)
    log.debug("refine[%s]: f %.4g -> %.4g in %d evaluations (%s)", method,
              res.trace[0] if len(res.trace) else np.nan, res.fun, res.n_evals, res.message)
    return res
