"""``refiner/particle``: annealed particles around the initialisation, window by window."""
from __future__ import annotations

from dataclasses import make_dataclass

from keypose_flow.engine.stage import param

from ._common import RefinerBase, common_params

_fields = dict(
    n_particles=param(60, "particles per annealing layer"),
    n_layers=param(10, "annealing layers (evaluations per window = particles x layers)"),
    spread=param(2.0, "initial diffusion in units of the parameters' typical steps"),
    decay=param(0.7, "diffusion multiplier from one layer to the next"),
    survival=param(0.5, "target fraction of effective particles after each re-weighting"),
    n_jobs=param(1, "joblib workers over particles (pays only for slow evaluations; see docs/refine.md)"),
    **common_params())
Params = make_dataclass("Params", [(k, type(v.default), v) for k, v in _fields.items()])
Params.__module__ = __name__


class ParticleRefiner(RefinerBase):
    """Stochastic refinement: particles re-weighted and re-sampled over annealing layers."""

    kind, name, version = "refiner", "particle", "2"
    Params = Params
    method = "particle"

    def method_options(self, params) -> dict:
        return dict(n_particles=params.n_particles, n_layers=params.n_layers, spread=params.spread,
                    decay=params.decay, survival=params.survival, n_jobs=params.n_jobs)
