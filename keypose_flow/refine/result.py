"""What an optimiser returns (:class:`RefineResult`) and the objective wrapper that records it."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["RefineResult", "CountingObjective"]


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
