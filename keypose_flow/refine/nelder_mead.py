"""Nelder-Mead simplex, started from the initialisation with a simplex shaped by the steps.

The iteration is scipy's (``scipy.optimize.minimize(method="Nelder-Mead")``, scipy 1.17
``_minimize_neldermead`` without bounds or callbacks, ported step for step, the same arithmetic), with
one difference in *how* points are evaluated: the initial simplex (d + 1 points) and every shrink step
(d points) are evaluated as one population (:func:`.population.evaluate_many`: one call of the
objective's ``values`` when it has one). The points, their order, the values and therefore the result
are scipy's (``tests/refine/test_nelder_mead.py`` compares the traces), including at the evaluation
budget: a shrink step cut by ``maxfev`` moves its first unevaluated vertex without a value, as scipy's
loop does.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..params import param
from .population import evaluate_many
from .result import BUDGET_EXHAUSTED, CONVERGED, NONFINITE, CountingObjective, RefineResult

__all__ = ["NelderMeadOptions", "nelder_mead", "simplex_search"]

_MAXFEV_MESSAGE = "Maximum number of function evaluations has been exceeded."
_SUCCESS_MESSAGE = "Optimization terminated successfully."


@dataclass
class NelderMeadOptions:
    """Options of :func:`nelder_mead` (the ``refiner/nelder_mead`` stage's own parameters)."""

    maxfev: int = param(300, "objective evaluations per window at most")
    xatol: float = param(1e-3, "simplex size at convergence (parameter units)")
    fatol: float = param(0.5, "objective spread at convergence")


class _Budget(Exception):
    """The evaluation budget ran out (scipy's ``_MaxFuncCallError``)."""


class _Evaluator:
    """Counts evaluations against ``maxfev`` and records them (one point or a population)."""

    def __init__(self, counted: CountingObjective, fun, maxfev: float):
        self.counted, self.fun, self.maxfev, self.n = counted, fun, maxfev, 0

    def one(self, x: np.ndarray) -> float:
        if self.n >= self.maxfev:
            raise _Budget
        self.n += 1
        return self.counted.record(x, float(self.fun(np.array(x))))

    def many(self, X: np.ndarray) -> np.ndarray:
        """Values of as many leading rows of X as the budget allows (the rest are not evaluated)."""
        k = int(max(0, min(len(X), self.maxfev - self.n)))
        if k == 0:
            return np.zeros(0)
        F = evaluate_many(self.fun, X[:k])
        self.n += k
        return np.array([self.counted.record(x, f) for x, f in zip(X[:k], F)])


def simplex_search(fun, sim: np.ndarray, maxfev: int, xatol: float, fatol: float, adaptive: bool,
                   counted: CountingObjective) -> tuple[int, int]:
    """scipy's Nelder-Mead loop from the simplex ``sim (d + 1, d)``; returns ``(warnflag, iterations)``.

    ``warnflag`` is 0 when the convergence test passed, 1 when ``maxfev`` ran out (scipy's codes).
    Every evaluation is recorded in ``counted`` (non-finite values count as ``+inf``).
    """
    sim = np.array(sim, float)
    N = sim.shape[1]
    if adaptive:
        dim = float(N)
        rho, chi, psi, sigma = 1, 1 + 2 / dim, 0.75 - 1 / (2 * dim), 1 - 1 / dim
    else:
        rho, chi, psi, sigma = 1, 2, 0.5, 0.5
    maxfun, maxiter = maxfev, np.inf
    ev = _Evaluator(counted, fun, maxfun)
    fsim = np.full((N + 1,), np.inf, dtype=float)
    F = ev.many(sim)
    fsim[:len(F)] = F
    ind = np.argsort(fsim)
    sim = np.take(sim, ind, 0)
    fsim = np.take(fsim, ind, 0)
    ind = np.argsort(fsim)
    fsim = np.take(fsim, ind, 0)
    sim = np.take(sim, ind, 0)
    iterations = 1
    while ev.n < maxfun and iterations < maxiter:
        try:
            if (np.max(np.ravel(np.abs(sim[1:] - sim[0]))) <= xatol
                    and np.max(np.abs(fsim[0] - fsim[1:])) <= fatol):
                break
            xbar = np.add.reduce(sim[:-1], 0) / N
            xr = (1 + rho) * xbar - rho * sim[-1]
            fxr = ev.one(xr)
            doshrink = 0
            if fxr < fsim[0]:
                xe = (1 + rho * chi) * xbar - rho * chi * sim[-1]
                fxe = ev.one(xe)
                if fxe < fxr:
                    sim[-1], fsim[-1] = xe, fxe
                else:
                    sim[-1], fsim[-1] = xr, fxr
            else:
                if fxr < fsim[-2]:
                    sim[-1], fsim[-1] = xr, fxr
                else:
                    if fxr < fsim[-1]:
                        xc = (1 + psi * rho) * xbar - psi * rho * sim[-1]
                        fxc = ev.one(xc)
                        if fxc <= fxr:
                            sim[-1], fsim[-1] = xc, fxc
                        else:
                            doshrink = 1
                    else:
                        xcc = (1 - psi) * xbar + psi * sim[-1]
                        fxcc = ev.one(xcc)
                        if fxcc < fsim[-1]:
                            sim[-1], fsim[-1] = xcc, fxcc
                        else:
                            doshrink = 1
                    if doshrink:
                        shrunk = sim[0] + sigma * (sim[1:] - sim[0])
                        F = ev.many(shrunk)
                        k = len(F)
                        sim[1:1 + k] = shrunk[:k]
                        fsim[1:1 + k] = F
                        if k < N:
                            # scipy moves the vertex, then the evaluation raises: no value for it
                            sim[1 + k] = shrunk[k]
                            raise _Budget
            iterations += 1
        except _Budget:
            pass
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    return (1 if ev.n >= maxfun else 0), iterations


def nelder_mead(fun, x0: np.ndarray, scale: np.ndarray, options: NelderMeadOptions | None = None,
                seed: Any = None) -> RefineResult:
    """Minimise ``fun`` by the Nelder-Mead simplex from ``x0``, ``x0 + scale_i e_i``.

    Parameters
    ----------
    fun : callable
        ``f(x (d,)) -> float``; non-finite values count as ``+inf``. With a ``values(X (N, d)) -> (N,)``
        method the initial simplex and every shrink step are one call each.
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
    x0 = np.asarray(x0, float).ravel()
    d = len(x0)
    simplex = np.vstack([x0, x0 + np.diag(np.asarray(scale, float))])
    with np.errstate(invalid="ignore", over="ignore"):     # +inf values: inf - inf in the convergence test
        warnflag, nit = simplex_search(fun, simplex, int(o.maxfev), float(o.xatol), float(o.fatol), d > 6,
                                       counted)
    if not np.isfinite(counted.best_f):
        status, message = NONFINITE, "every objective value was non-finite"
    else:
        status = CONVERGED if warnflag == 0 else BUDGET_EXHAUSTED
        message = _SUCCESS_MESSAGE if warnflag == 0 else _MAXFEV_MESSAGE
    return RefineResult(x=np.array(counted.best_x), fun=float(counted.best_f), success=status == CONVERGED,
                        status=status, message=message, nfev=len(counted.values), nit=int(nit),
                        budget=int(o.maxfev), method="nelder_mead", trace=counted.trace)
