"""Ablation baseline: the best hypothesis in each expected window, no spatial or heading consistency.

Windows of one cycle (Nc frames, scaled with the fps) are laid out around the strongest hypothesis
(centres at f_best + k Nc); each window keeps its strongest hypothesis with the detector's heading.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.linking.common import Track
from keypose_flow.params import param

__all__ = ["GreedyParams", "link_greedy"]


@dataclass
class GreedyParams:
    """Constants of the greedy linker (the ``linker/greedy`` stage's parameters).

    Attributes
    ----------
    cycle_frames : float
        Nc at ``reference_fps``.
    reference_fps : float
    min_score : float
        Windows whose best score is below this retain nothing.
    """

    cycle_frames: float = param(30.0, "Nc: frames per key-posture cycle at reference_fps", low=0, low_open=True)
    reference_fps: float = param(25.0, "fps at which cycle_frames is given", low=0, low_open=True)
    min_score: float = param(0.0, "windows whose best score is lower keep nothing")


def link_greedy(hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, fps: float,
                params: GreedyParams | None = None) -> Track:
    """Strongest hypothesis per expected cycle window (see module docstring); arguments as
    :func:`keypose_flow.linking.viterbi.link_viterbi`."""
    p = params or GreedyParams()
    if fps <= 0:
        raise ValueError(f"link_greedy: fps must be > 0, got {fps}")
    frame = np.asarray(hyp["frame"], int)
    score = np.asarray(hyp["score"], float)
    ok = np.all(np.isfinite(ground_xy), 1) & np.isfinite(heading)
    if not ok.any():
        return Track.from_selection(np.zeros(0, int), np.zeros(0), hyp, ground_xy, 0.0, "greedy: nothing")
    Nc = p.cycle_frames * fps / p.reference_fps
    idx = np.flatnonzero(ok)
    f0 = frame[idx[np.argmax(score[idx])]]
    win = np.floor((frame[idx] - f0) / Nc + 0.5).astype(int)
    order = np.lexsort((-score[idx], win))
    w_sorted = win[order]
    first = np.r_[True, w_sorted[1:] != w_sorted[:-1]]
    sel = idx[order[first]]
    sel = sel[score[sel] >= p.min_score]
    return Track.from_selection(sel, heading[sel], hyp, ground_xy, float(score[sel].sum()),
                                f"greedy: {len(sel)} windows")
