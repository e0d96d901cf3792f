"""Evaluating many parameter vectors in one call (the optimisers' populations).

An objective may offer ``values(X (N, d)) -> (N,)`` beside ``f(x) -> float`` (the refiner's
:class:`~.objective.Objective` does, and so does the windows' ``FixedParameters`` wrapper around it);
:func:`evaluate_many` uses it when present and falls back to one call per row otherwise, so that any
callable still works. The values must be those ``f`` gives row by row (the refiner's objective computes
``f(x)`` as ``values(x[None])[0]``).
"""
from __future__ import annotations

import numpy as np

__all__ = ["evaluate_many", "has_values"]


def has_values(fun) -> bool:
    """Whether ``fun`` evaluates populations itself (a callable ``values`` attribute)."""
    return callable(getattr(fun, "values", None))


def evaluate_many(fun, X: np.ndarray) -> np.ndarray:
    """Values (N,) float of ``fun`` at the rows of ``X (N, d)``: one ``fun.values(X)`` call when the
    objective has one, else ``fun(x)`` row by row."""
    X = np.atleast_2d(np.asarray(X, float))
    if len(X) == 0:
        return np.zeros(0)
    if has_values(fun):
        v = np.asarray(fun.values(X), float).reshape(-1)
        if v.shape != (len(X),):
            raise ValueError(f"evaluate_many: {type(fun).__name__}.values returned {v.shape[0]} values for "
                             f"{len(X)} points")
        return v
    return np.array([float(fun(np.array(x))) for x in X])
