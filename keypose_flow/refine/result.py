"""What an optimiser returns (:class:`RefineResult`) and the objective wrapper that records it."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["RefineResult", "CountingObjective", "CONVERGED", "BUDGET_EXHAUSTED", "NONFINITE"]


#: ``RefineResult.status``: converged (Nelder-Mead) or spent its fixed budget (particles)
CONVERGED = 0
#: the evaluation budget ran out before the method's convergence test passed (Nelder-Mead's ``maxfev``)
BUDGET_EXHAUSTED = 1
#: every objective value was non-finite
NONFINITE = 3

STATUS_NAMES = {CONVERGED: "converged", BUDGET_EXHAUSTED: "budget exhausted", NONFINITE: "non-finite"}


@dataclass
class RefineResult:
    """Outcome of :func:`~.optimize.refine`, in the manner of ``scipy.optimize.OptimizeResult``.

    Attributes
    ----------
    x : ndarray of shape (d,)
        Best parameters found (also when ``success`` is False).
    fun : float
        Objective at ``x``.
    success : bool
        True when ``status`` is :data:`CONVERGED`.
    status : int
        :data:`CONVERGED` (0), :data:`BUDGET_EXHAUSTED` (1) or :data:`NONFINITE` (3).
    message : str
    nfev : int
        Objective evaluations spent.
    nit : int
        Iterations (simplex steps; annealing layers).
    budget : int
        Evaluations the method was allowed (``maxfev``; particles x layers).
    method : str
        ``"nelder_mead"`` or ``"particle"``.
    trace : ndarray of shape (nfev,)
        Objective value of every evaluation, in order.
    """

    x: np.ndarray
    fun: float
    success: bool
    status: int
    message: str
    nfev: int
    nit: int
    budget: int
    method: str
    trace: np.ndarray = field(repr=False)

    def __bool__(self) -> bool:
        return bool(self.success)

    @property
    def budget_exhausted(self) -> bool:
        """The method stopped because its evaluation budget ran out (not by its convergence test)."""
        return self.status == BUDGET_EXHAUSTED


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
