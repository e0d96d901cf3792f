"""The ``poses`` artefact: one body pose per frame (initialisers and refiners)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import ArtefactView, array, nested, scalar

__all__ = ["Poses", "PoseSequence", "ChainPoses", "ChainCandidates", "ChainKeys", "chain_track"]


@dataclass(kw_only=True)
class PoseSequence(ArtefactView):
    """Per-frame poses, t = 0 … T−1 (docs/ARCHITECTURE.md, "poses"): the fields every pose sequence has
    (:class:`Poses` adds the candidate chains of walking, :class:`ChainPoses` one candidate's detections).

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


@dataclass(kw_only=True)
class ChainPoses(PoseSequence):
    """The poses of one candidate chain (the initialiser's ``candidates``, the refiner's ``runner_up``):
    the :class:`PoseSequence` fields plus the chain's detections (docs/link.md, "Candidate chains")."""

    artefact = "poses (candidate chain)"
    chain: str | None = scalar("str", "refiners (runner_up): the chain's name", optional=True)
    chain_frame: np.ndarray | None = array((None,), "int", "the chain's detection frames, increasing",
                                           optional=True)
    chain_key_phase: np.ndarray | None = array((None,), "float", "initialisers: the cycle phase each detection "
                                               "is taken for, in [0, 1)", optional=True)
    chain_ground_xy: np.ndarray | None = array((None, 2), "float", "initialisers: the detections' ground "
                                               "positions, metres", optional=True)
    chain_heading: np.ndarray | None = array((None,), "float", "initialisers: the detections' hip-line "
                                             "headings, radians", optional=True)
    chain_key: np.ndarray | None = array((None,), "int", "initialisers: the detections' key postures (the "
                                         "motion model's index)", optional=True)


@dataclass(kw_only=True)
class ChainCandidates(ArtefactView):
    """The initialiser's candidate chains beside the kept one (walking; docs/link.md)."""

    artefact = "poses.candidates"
    producers = "initializer/interpolate (walking)"
    mirror: ChainPoses | None = nested(ChainPoses, "the kept detections with the other leg in front")
    shifted: ChainPoses | None = nested(ChainPoses, "the linker's rival chain (half a cycle away)")
    shifted_mirror: ChainPoses | None = nested(ChainPoses, "the rival chain's detections with the other leg in "
                                               "front")


@dataclass(kw_only=True)
class ChainKeys(ArtefactView):
    """The key postures of the chain a walking motion follows: where the chosen chain puts each key
    posture, in the fields of the ``track`` artefact its consumers read (contact sheet, trajectory,
    evaluation: :func:`chain_track`).

    For the linker's kept chain and its rival (``shifted``) these are the chain's detections; for the
    ``mirror`` chain (the same detections, the other leg in front) the frames about half a cycle from each
    detection where the refined motion passes the key posture, at the refined root.

    Attributes
    ----------
    frame : ndarray of shape (K,), int
    ground_xy : ndarray of shape (K, 2), metres
    heading : ndarray of shape (K,), radians (hip line)
    key : ndarray of shape (K,), int
        The motion model's key posture (the track's ``key``).
    """

    artefact = "poses.chain_keys"
    producers = "a refiner/* stage with candidate chains (walking)"

    frame: np.ndarray = array((None,), "int", "frames of the chain's key postures, increasing")
    ground_xy: np.ndarray = array((None, 2), "float", "ground positions there, metres")
    heading: np.ndarray = array((None,), "float", "hip-line headings there, radians")
    key: np.ndarray = array((None,), "int", "key posture (the motion model's index)")

    def _check(self):
        n = len(self.frame)
        for name in ("ground_xy", "heading", "key"):
            if len(getattr(self, name)) != n:
                return name, f"has {len(getattr(self, name))} rows, frame {n}"
        return None


@dataclass(kw_only=True)
class Poses(PoseSequence):
    """The ``poses`` artefact: a :class:`PoseSequence`, and for walking with candidate chains
    (docs/link.md, "Candidate chains") the initialiser's candidates and the refiner's choice between
    them. Artefacts written before these fields were declared load unchanged (they are optional)."""

    candidates: ChainCandidates | None = nested(ChainCandidates, "initialisers (walking): the candidate chains "
                                                "beside the kept one")
    chain: str | None = scalar("str", "refiners: the chain refined ('kept', 'mirror', 'shifted' or "
                               "'shifted_mirror')", optional=True)
    chain_frame: np.ndarray | None = array((None,), "int", "refiners: that chain's detection frames", optional=True)
    chain_keys: ChainKeys | None = nested(ChainKeys, "refiners: the key postures of the chain refined (what the "
                                          "contact sheet, trajectory and evaluation show: chain_track)")
    chain_names: np.ndarray | None = array(("C",), "str", "refiners: the candidate chains compared ('kept' first)",
                                           optional=True)
    chain_evidence: np.ndarray | None = array(("C",), "float", "refiners: each candidate's screened image "
                                              "evidence, nats per frame (lower is better; NaN: left out)",
                                              optional=True)
    chain_margin: float | None = scalar("float", "refiners: the runner-up's evidence minus the winner's, nats per "
                                        "frame (negative: the kept chain stayed against better evidence)",
                                        optional=True)
    chain_span: np.ndarray | None = array((2,), "int", "refiners: first and last frame compared", optional=True)
    chain_phase_offset: np.ndarray | None = array(("C",), "float", "refiners: median |phase - the winner's| of "
                                                  "each candidate, cycles (~0.5: the other leg in front)",
                                                  optional=True)
    chain_screen_evals: int | None = scalar("int", "refiners: objective evaluations spent screening", optional=True)
    chain_ambiguous: bool | None = scalar("bool", "refiners: left_right_ambiguous fired (the runner-up is "
                                          "refined and exported too)", optional=True)
    chain_likelihood: np.ndarray | None = array(("C",), "float", "refiners: the pixel-likelihood part of "
                                                "chain_evidence, nats per frame", optional=True)
    chain_edge: np.ndarray | None = array(("C",), "float", "refiners: the edge-term part of chain_evidence, nats "
                                          "per frame", optional=True)
    chain_margin_z: float | None = scalar("float", "refiners: chain_margin in standard errors of the per-frame "
                                          "differences (NaN: fewer than 3 frames)", optional=True)
    chain_cues_disagree: bool | None = scalar("bool", "refiners: the likelihood and the edge term prefer "
                                              "different members of the winner / runner-up pair", optional=True)
    runner_up: ChainPoses | None = nested(ChainPoses, "refiners, when ambiguous: the runner-up chain's refined "
                                          "poses")
    runner_up_chain: str | None = scalar("str", "refiners, when ambiguous: the runner-up chain's name",
                                         optional=True)


def chain_track(poses, track):
    """The key postures a consumer of refined poses shows: the chain the poses follow (``chain_keys``,
    when a refiner chose another candidate chain than the linker's kept one), in the fields of the
    ``track`` artefact; else ``track`` itself (None stays None).

    Parameters
    ----------
    poses : mapping or Poses
        Refined (or initial) poses.
    track : mapping or None
        The linker's track artefact (None: no track connected, None is returned).

    Returns
    -------
    mapping or None
        ``track`` with ``frame``, ``ground_xy``, ``heading`` and ``key`` those of the chosen chain's key
        postures (the fields tied to the linker's detections — ``hypothesis``, ``alpha``,
        ``frame_heading`` — left out).
    """
    if isinstance(poses, Poses):
        keys, chain = poses.chain_keys, poses.chain
    else:
        keys, chain = poses.get("chain_keys"), poses.get("chain")
    if track is None or keys is None or str(chain if chain is not None else "kept") == "kept":
        return track
    keys = ChainKeys.from_artefact(keys, "chain_track: poses 'chain_keys'")
    out = {k: v for k, v in dict(track).items() if k not in ("hypothesis", "alpha", "frame_heading")}
    out.update(frame=keys.frame, ground_xy=keys.ground_xy, heading=keys.heading, key=keys.key)
    return out
