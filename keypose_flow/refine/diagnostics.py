"""What the refiners report about their result: per-window outcomes of the optimisation and the
image support of the refined body (the thresholds of both)."""
from __future__ import annotations

from dataclasses import dataclass

from ..params import param

__all__ = ["DiagnosticSettings"]


@dataclass
class DiagnosticSettings:
    """Thresholds of the refiners' diagnostics (their stages' parameters)."""

    min_improvement: float = param(0.01, "diagnostic: a window whose objective improved by less than this "
                                         "fraction of |L(start)| counts as ending near its start")
    support_threshold: float = param(30.0, "diagnostic: a pixel differs from the background when its largest "
                                           "channel difference exceeds this, grey levels")
    support_ratio: float = param(0.55, "diagnostic: frames whose image support is below this times the median "
                                       "are reported")
    support_min_frames: int = param(3, "diagnostic: shortest run of unsupported frames reported")
