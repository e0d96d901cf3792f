"""Nelder-Mead through scipy, started from the initialisation with a simplex shaped by the steps."""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..params import param
from .result import BUDGET_EXHAUSTED, CONVERGED, NONFINITE, CountingObjective, RefineResult

__all__ = ["NelderMeadOptions", "nelder_mead"]


@dataclass
class NelderMeadOptions:
    """Options of :func:`nelder_mead` (the ``refiner/nelder_mead`` stage's own parameters)."""

    maxfev: int = param(300, "objective evaluations per window at most")
    xatol: float = param(1e-3, "simplex size at convergence (parameter units)")
    fatol: float = param(0.5, "objective spread at convergence")


def nelder_mead(fun, x0: np.ndarray, scale: np.ndarray, options: NelderMeadOptions | None = None,
                seed: Any = None) -> RefineResult:
    """Minimise ``fun`` by scipy's Nelder-Mead from the simplex ``x0``, ``x0 + scale_i e_i``.

    Parameters
    ----------
    fun : callable
        ``f(x (d,)) -> float``; non-finite values count as ``+inf``.
    x0 : ndarray of shape (d,)
    scale : ndarray of shape (d,)
        Edge of the initial simplex along each parameter.
    options : NelderMeadOptions, optional
        Any object with its fields (a stage's ``Params`` that subclasses it).
    seed : ignored
        Nelder-Mead is deterministic.

    Returns
    -------
    RefineResult
        Above 6 parameters the simplex adapts its coefficients to the dimension (Gao and Han 2012).
    """
    o = options if options is not None else NelderMeadOptions()
    counted = CountingObjective(fun)
    d = len(x0)
    simplex = np.vstack([x0, x0 + np.diag(scale)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        from scipy.optimize import minimize  # lazy: scipy costs ~0.1-1 s at import, a cached run never calls this
        res = minimize(counted, x0, method="Nelder-Mead",
                       options=dict(maxfev=int(o.maxfev), xatol=o.xatol, fatol=o.fatol,
                                    initial_simplex=simplex, adaptive=d > 6))
    if not np.isfinite(counted.best_f):
        status, message = NONFINITE, "every objective value was non-finite"
    else:
        status, message = (CONVERGED if res.status == 0 else BUDGET_EXHAUSTED), str(res.message)
    return RefineResult(x=np.array(counted.best_x), fun=float(counted.best_f), success=status == CONVERGED,
                        status=status, message=message, nfev=len(counted.values), nit=int(res.nit),
                        budget=int(o.maxfev), method="nelder_mead", trace=counted.trace)
