"""Refinement of the initial poses: initialisation, background synthesis, appearance models, the
pixel likelihood (Eq. 9-10), the objective (Eq. 7, 16) and the optimisers (steps 6-9 of DESIGN.md).
See docs/refine.md."""
from .optimize import NelderMeadOptions, ParticleOptions, RefineResult, refine

__all__ = ["RefineResult", "refine", "NelderMeadOptions", "ParticleOptions"]
