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
    body_scale : float
        Size of the body relative to the standard body (:mod:`keypose_flow.mocap.standard`): every bone,
        every part radius and the root's height and sway are ``body_scale`` times the standard ones,
        about the motion model's ground reference point (:func:`keypose_flow.refine.poses.scale_about_ground`).
        ``joints``, ``markers`` and ``root_pos`` already include it; whatever renders a body from these
        poses uses ``standard_body(scale=body_scale)`` and a skeleton ``.scaled(body_scale)``.
        1.0 (the standard body) when the artefact has none (artefacts written before it existed).
    frame_kind : ndarray of shape (T,), int8
        How each frame's pose came about: 0 refined (fitted to the video), 1 interpolated between
        detections, 2 held (the nearest value or the motion model's end pose), 3 extrapolated beyond the
        detections (:mod:`keypose_flow.refine.initialize`). All 0 when the artefact has none.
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
    body_scale: float | None = scalar("float", "body size / the standard body's (1.0 when absent)",
                                      optional=True)
    frame_kind: np.ndarray | None = array(("T",), "int", "0 refined, 1 interpolated, 2 held, 3 extrapolated "
                                          "(all 0 when absent)", optional=True)

    def __post_init__(self):
        if self.body_scale is None:
            self.body_scale = 1.0
        if self.frame_kind is None:
            self.frame_kind = np.zeros(np.shape(self.phase)[0], np.int8)

    def _check(self) -> tuple[str, str] | None:
        if not (np.isfinite(self.body_scale) and self.body_scale > 0):
            return "body_scale", f"must be a positive finite factor, got {self.body_scale}"
        return None

    @property
    def n_frames(self) -> int:
        """T."""
        return int(self.phase.shape[0])
