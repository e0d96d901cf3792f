"""``refiner/nelder_mead``: scipy's Nelder-Mead simplex over the same reduced parameters."""
from __future__ import annotations

from dataclasses import make_dataclass

from keypose_flow.engine.stage import param

from ._common import RefinerBase, common_params

_fields = dict(
    maxfev=param(300, "objective evaluations per window at most"),
    xatol=param(1e-3, "simplex size at convergence (parameter units)"),
    fatol=param(0.5, "objective spread at convergence"),
    **common_params())
Params = make_dataclass("Params", [(k, type(v.default), v) for k, v in _fields.items()])
Params.__module__ = __name__


class NelderMeadRefiner(RefinerBase):
    """Deterministic refinement by the Nelder-Mead simplex started at the initialisation."""

    kind, name, version = "refiner", "nelder_mead", "2"
    Params = Params
    method = "nelder_mead"

    def method_options(self, params) -> dict:
        return dict(maxfev=params.maxfev, xatol=params.xatol, fatol=params.fatol)
