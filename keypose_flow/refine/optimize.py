"""One front door for the refiners, in the manner of ``scipy.optimize.minimize``.

>>> import numpy as np
>>> f = lambda x: float(((x - 3.0) ** 2).sum())
>>> r = refine(f, np.zeros(2), method="nelder_mead", scale=np.ones(2), xatol=1e-4, fatol=1e-6)
>>> bool(np.allclose(r.x, 3.0, atol=1e-3)), r.nfev == len(r.trace)
(True, True)

``method="particle"``: annealed particles thrown around the initialisation (:mod:`.particle`);
``method="nelder_mead"``: scipy's Nelder-Mead simplex started from ``x0`` and ``x0 + scale_i e_i``
(:mod:`.nelder_mead`). Each method's options are one dataclass (:class:`ParticleOptions`,
:class:`NelderMeadOptions`), the only place their defaults are set; the refiner stages' ``Params``
subclass them. Both return a :class:`RefineResult` with the objective value of every evaluation in
order (``trace``); both are deterministic for a given seed. Non-finite objective values count as ``+inf``.
"""
from __future__ import annotations

import dataclasses
import logging
from typing import Any, Callable

import numpy as np

from .nelder_mead import NelderMeadOptions, nelder_mead
from .particle import ParticleOptions, annealed_particles
from .result import CountingObjective, RefineResult

__all__ = ["RefineResult", "refine", "METHODS", "CountingObjective", "NelderMeadOptions",
           "ParticleOptions", "method_of"]

log = logging.getLogger(__name__)

#: method name -> (options dataclass, minimiser ``f(fun, x0, scale, options, seed=...)``)
METHODS: dict[str, tuple[type, Callable[..., RefineResult]]] = {
    "particle": (ParticleOptions, annealed_particles),
    "nelder_mead": (NelderMeadOptions, nelder_mead),
}


def method_of(options: Any) -> str:
    """The method whose options class ``options`` is (or subclasses), e.g. a refiner stage's Params."""
    for name, (cls, _) in METHODS.items():
        if isinstance(options, cls):
            return name
    raise TypeError(f"refine: options must be one of {[c.__name__ for c, _ in METHODS.values()]} (or a "
                    f"subclass), got {type(options).__name__}")


def refine(objective: Callable[[np.ndarray], float], x0: np.ndarray, method: str | None = None,
           scale: np.ndarray | float | None = None, seed: Any = 0, options: Any = None,
           **kwargs: Any) -> RefineResult:
    """Minimise ``objective`` starting from ``x0``.

    Parameters
    ----------
    objective : callable
        ``f(x (d,)) -> float``. For ``n_jobs > 1`` with the particle method it must pickle.
    x0 : ndarray of shape (d,)
        Initial parameters (the initialisation); always evaluated.
    method : {"particle", "nelder_mead"}, optional
        Default: the method of ``options``, else ``"particle"``.
    scale : float or ndarray of shape (d,), optional
        Typical size of a useful step per parameter (particle spread, initial simplex edge).
        Default 0.1 * max(|x0|, 1).
    seed : int or numpy.random.Generator
        Randomness of the particle method (Nelder-Mead is deterministic and ignores it).
    options : ParticleOptions or NelderMeadOptions, optional
        The method's options (or an object subclassing them, such as a refiner stage's Params).
    **kwargs
        Instead of ``options``: its fields by name (particle — ``n_particles``, ``n_layers``, ``spread``,
        ``decay``, ``survival``, ``n_jobs``; nelder_mead — ``maxfev``, ``xatol``, ``fatol``); unknown
        names raise.

    Returns
    -------
    RefineResult
    """
    if options is not None:
        m = method_of(options)
        if method is not None and method != m:
            raise ValueError(f"refine: method {method!r} but options of {m!r}")
        if kwargs:
            raise TypeError(f"refine: pass the options either as `options` or by name, not both "
                            f"({sorted(kwargs)})")
        method = m
    method = "particle" if method is None else method
    if method not in METHODS:
        raise ValueError(f"refine: unknown method {method!r}; known methods: {sorted(METHODS)}")
    cls, minimise = METHODS[method]
    if options is None:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(kwargs) - known
        if unknown:
            raise TypeError(f"refine: unknown options {sorted(unknown)} for method {method!r}; "
                            f"known: {sorted(known)}")
        options = cls(**kwargs)
    x0 = np.asarray(x0, float).ravel()
    if x0.size == 0 or not np.all(np.isfinite(x0)):
        raise ValueError(f"refine: x0 must be a non-empty finite vector, got {x0}")
    if scale is None:
        scale = 0.1 * np.maximum(np.abs(x0), 1.0)
    scale = np.broadcast_to(np.asarray(scale, float), x0.shape).copy()
    if np.any(scale <= 0) or not np.all(np.isfinite(scale)):
        raise ValueError(f"refine: scale must be positive and finite, got {scale}")
    res = minimise(objective, x0, scale, options, seed=seed)
    log.debug("refine[%s]: f %.4g -> %.4g in %d evaluations (%s)", method,
              res.trace[0] if len(res.trace) else np.nan, res.fun, res.nfev, res.message)
    return res
