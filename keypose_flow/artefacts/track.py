"""The ``track`` artefact: the retained detections of a linker and the trajectory through them."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import ArtefactView, array, scalar

__all__ = ["Track"]


@dataclass(kw_only=True)
class Track(ArtefactView):
    """K retained detections out of N hypotheses (docs/ARCHITECTURE.md, "track").

    Attributes
    ----------
    frame : ndarray of shape (K,), int
    ground_xy : ndarray of shape (K, 2), metres
    heading : ndarray of shape (K,), radians
        Hip-line heading (what the detector and the ground truth measure).
    frame_heading : ndarray of shape (K,), radians
        The motion model's frame heading (what the initialiser places the model with).
    alpha : ndarray of shape (K, m)
    key : ndarray of shape (K,), int
    hypothesis : ndarray of shape (K,), int
        Index into the hypotheses.
    rejected : ndarray of shape (N,), bool
    traj_frame : ndarray of shape (L,), int
    traj_xy : ndarray of shape (L, 2), metres
    traj_heading : ndarray of shape (L,), radians (frame heading)
    score : float
    success : bool
    message : str
    rival_frame, rival_score_gap : optional
        ``linker/viterbi``: the best chain kept away from the retained detections, and how far below
        the retained one it scores (``inf`` without one).
    rival_ground_xy, rival_heading, rival_frame_heading, rival_alpha, rival_key, rival_hypothesis : optional
        ``linker/viterbi``: the rival chain's detections (R of them) as the retained ones' fields, so
        that the initialiser and the refiner can take it through init and refine as a candidate
        (docs/link.md, "Candidate chains").
    motion : ndarray of shape (T,), optional
        ``linker/golf_pair``: the golfer's frame-difference motion (static camera).
    """

    artefact = "track"
    producers = "a linker/* stage (linker/viterbi, linker/golf_pair, linker/greedy)"

    frame: np.ndarray = array(("K",), "int", "frames of the retained detections")
    ground_xy: np.ndarray = array(("K", 2), "float", "ground positions, metres")
    heading: np.ndarray = array(("K",), "float", "hip-line headings, radians")
    frame_heading: np.ndarray = array(("K",), "float", "motion-model frame headings, radians")
    alpha: np.ndarray = array(("K", "m"), "float", "motion-model coefficients")
    key: np.ndarray = array(("K",), "int", "key posture of each detection")
    hypothesis: np.ndarray = array(("K",), "int", "index into the hypotheses")
    rejected: np.ndarray = array(("N",), "bool", "hypotheses left out")
    traj_frame: np.ndarray = array(("L",), "int", "every frame from the first to the last detection")
    traj_xy: np.ndarray = array(("L", 2), "float", "interpolated ground positions, metres")
    traj_heading: np.ndarray = array(("L",), "float", "interpolated frame headings, radians")
    score: float = scalar("float", "the linker's objective")
    success: bool = scalar("bool", "two or more detections were linked")
    message: str = scalar("str", "what the linker did")
    rival_frame: np.ndarray | None = array(("R",), "int", "frames of the rival chain (linker/viterbi)",
                                           optional=True)
    rival_score_gap: float | None = scalar("float", "retained minus rival score (linker/viterbi)",
                                           optional=True)
    rival_ground_xy: np.ndarray | None = array(("R", 2), "float", "rival chain: ground positions, metres",
                                               optional=True)
    rival_heading: np.ndarray | None = array(("R",), "float", "rival chain: hip-line headings, radians",
                                             optional=True)
    rival_frame_heading: np.ndarray | None = array(("R",), "float", "rival chain: frame headings, radians",
                                                   optional=True)
    rival_alpha: np.ndarray | None = array(("R", "m"), "float", "rival chain: motion-model coefficients",
                                           optional=True)
    rival_key: np.ndarray | None = array(("R",), "int", "rival chain: key posture of each detection",
                                         optional=True)
    rival_hypothesis: np.ndarray | None = array(("R",), "int", "rival chain: index into the hypotheses",
                                                optional=True)
    motion: np.ndarray | None = array(("T",), "float", "golfer's frame-difference motion (linker/golf_pair)",
                                      optional=True)

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    def _check(self):
        h = self.hypothesis
        if h.size and (h.min() < 0 or h.max() >= len(self.rejected)):
            return "hypothesis", f"indices span {int(h.min())}..{int(h.max())} but rejected has " \
                                 f"{len(self.rejected)} hypotheses"
        return None
