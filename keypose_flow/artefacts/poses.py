"""The ``poses`` artefact: one body pose per frame (initialisers and refiners)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import ArtefactView, array, scalar

__all__ = ["Poses"]


@dataclass(kw_only=True)
class Poses(ArtefactView):
    """Per-frame poses, t = 0 … T−1 (docs/ARCHITECTURE.md, "poses").

    Attributes
    ----------
    phase : ndarray of shape (T,)
    alpha : ndarray of shape (T, m)
    root_pos : ndarray of shape (T, 3), world metres (the CMU root)
    heading : ndarray of shape (T,), radians
    rotations : ndarray of shape (T, B, 3)
        Local rotation vectors, the root's in world axes.
    joints : ndarray of shape (T, B, 3), world metres
    markers : ndarray of shape (T, 15, 3), world metres
    valid : ndarray of shape (T,), bool
    trace, n_evals, image_support : optional
        Refiners: objective values (E,), evaluations, foreground support (T,).
    """

    artefact = "poses"
    producers = "an initializer/* or refiner/* stage"

    phase: np.ndarray = array(("T",), "float", "motion phase μ")
    alpha: np.ndarray = array(("T", "m"), "float", "motion-model coefficients")
    root_pos: np.ndarray = array(("T", 3), "float", "root position, world metres")
    heading: np.ndarray = array(("T",), "float", "heading, radians")
    rotations: np.ndarray = array(("T", "B", 3), "float", "local rotation vectors, radians")
    joints: np.ndarray = array(("T", "B", 3), "float", "bone end positions, world metres")
    markers: np.ndarray = array(("T", 15, 3), "float", "HumanEva virtual markers, world metres")
    valid: np.ndarray = array(("T",), "bool", "frames between (or extrapolated beyond) detections")
    trace: np.ndarray | None = array(("E",), "float", "objective values of the refiner", optional=True)
    n_evals: int | None = scalar("int", "objective evaluations of the refiner", optional=True)
    image_support: np.ndarray | None = array(("T",), "float", "foreground support of the refined body",
                                             optional=True)

    @property
    def n_frames(self) -> int:
        """T."""
        return int(self.phase.shape[0])
