"""``refiner/particle``: annealed particles around the initialisation, window by window."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.refine.chains import ChainSettings
from keypose_flow.refine.diagnostics import DiagnosticSettings
from keypose_flow.refine.particle import ParticleOptions
from keypose_flow.refine.windows import RefineSettings

from .base import RefinerBase


@dataclass
class Params(ChainSettings, DiagnosticSettings, RefineSettings, ParticleOptions):
    """The particles' options, the objective's settings, the diagnostics' thresholds and the choice between
    candidate chains (all core)."""


class ParticleRefiner(RefinerBase):
    """Stochastic refinement: particles re-weighted and re-sampled over annealing layers."""

    kind, name, version = "refiner", "particle", "3"
    Params = Params
