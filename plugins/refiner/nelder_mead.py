"""``refiner/nelder_mead``: scipy's Nelder-Mead simplex over the same reduced parameters."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.refine.chains import ChainSettings
from keypose_flow.refine.diagnostics import DiagnosticSettings
from keypose_flow.refine.nelder_mead import NelderMeadOptions
from keypose_flow.refine.windows import RefineSettings

from .base import RefinerBase


@dataclass
class Params(ChainSettings, DiagnosticSettings, RefineSettings, NelderMeadOptions):
    """The simplex's options, the objective's settings, the diagnostics' thresholds and the choice between
    candidate chains (all core)."""


class NelderMeadRefiner(RefinerBase):
    """Deterministic refinement by the Nelder-Mead simplex started at the initialisation."""

    kind, name, version = "refiner", "nelder_mead", "3"
    Params = Params
