"""Which chain of key postures the refined motion follows: candidates through init and refine, compared
on image evidence (#15 item 2, docs/link.md "Candidate chains").

Seen from the side, with both legs dressed alike, a walker's left-leg-forward key posture and its mirror
(the right leg forward, half a cycle later) look the same to the detector, so the linker's score cannot
tell the chain that has the legs right from the one half a cycle off: on the stress world the linker kept
the wrong one on several scenes and the rival it rejected matched the truth within 1–3 frames, with score
gaps (2.33, 1.07) no smaller than those of correct tracks (2.26). This module lets the image decide:

* the **candidates** (:class:`ChainCandidate`): the linker's retained chain (``kept``); the same
  detections with the other leg in front (``mirror``: every key phase + ½, the frame heading corrected
  for the hip line's opposite twist); the linker's rival, the best chain half a cycle away (``shifted``,
  its own detections, frames and positions); and the rival's mirror (``shifted_mirror``); and, derived
  by the refiner (:func:`phase_shifted`), each chain's detections a quarter cycle on and back
  (``quarter``/``three_quarter``, ``shifted_quarter``/``shifted_three_quarter``): seen from the front or
  the back the detector's key phase can be a quarter cycle off;
* each is initialised (the ``initializer/interpolate`` stage writes them into its poses artefact,
  ``candidates``) and **screened** when needed: its windows between detections refined on a reduced
  evaluation budget (``screen_budget`` of the refiner's), with its own appearance model (learned where its
  own initial poses project, so that colour favours none of them);
* the screened motions are scored by the image alone on the frames every candidate covers
  (:func:`sequence_evidence`: :func:`keypose_flow.refine.evidence.image_evidence`, the objective's
  likelihood term plus the edge term that tells near from far limbs; lower is better, nats per frame), in
  two decisions (:func:`choose_chain`): the phase among the four of a chain's detections
  (``leg_switch_margin`` for its mirror, ``phase_switch_margin`` for a quarter cycle), the detections
  between the kept ones and the rival's (``switch_margin``, the linker's choice is the prior); the
  runner-up is the winner's mirror and the **margin** its evidence minus the winner's, per frame;
* the refiner then refines the winner on the full budget (the kept chain's full refinement is the one
  the refiner ran before this module existed, bit for bit), and when the choice is ambiguous
  (:meth:`ChainChoice.ambiguous`: a small margin, a margin within the noise of the frames scored, the
  two cues disagreeing, or, with ``rival_warns``, the rival having won) also the runner-up, which the
  exports write beside the main files.

Core module: no plugin, no engine.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..chain_groups import SAME_DETECTIONS as _SAME_DETECTIONS
from ..params import param
from .initialize import InitialMotion
from .objective import model_joints

__all__ = ["CandidateSettings", "ChainSettings", "ChainCandidate", "ChainChoice", "candidate_names", "mirror_frame_heading",
           "reduced_options", "common_span", "sequence_evidence", "choose_chain", "chain_key_postures", "CANDIDATES",
           "PHASE_SHIFTS", "phase_shifted", "hip_twist", "swapped_legs"]

#: the candidates :func:`choose_chain` screens whatever it decides (scored for the record)
RECORDED = ("kept", "mirror", "shifted", "quarter", "three_quarter")
#: the candidate chains a walking track can be taken through (``kept`` always is)
CANDIDATES = ("kept", "mirror", "shifted", "shifted_mirror")
#: each chain of detections and the same detections with the other leg in front: the leg order is decided
#: between the members of a group (same frames, same positions), never across chains of other frames
MIRROR_OF = {"kept": "mirror", "mirror": "kept", "shifted": "shifted_mirror", "shifted_mirror": "shifted",
             "quarter": "three_quarter", "three_quarter": "quarter",
             "shifted_quarter": "shifted_three_quarter", "shifted_three_quarter": "shifted_quarter"}
#: a chain's detections taken a quarter cycle on (``quarter``) or back (``three_quarter``): {name: (the chain
#: they are derived from, cycles)}; the refiner derives them (:func:`phase_shifted`). Seen from the front or
#: the back, the posture with the legs apart and the one with the legs passing differ little, and the
#: detector's key phase can be a quarter cycle off (stress w18, w35), where neither the chain nor its mirror
#: has the legs right
PHASE_SHIFTS = {"quarter": ("kept", 0.25), "three_quarter": ("kept", 0.75),
                "shifted_quarter": ("shifted", 0.25), "shifted_three_quarter": ("shifted", 0.75)}
#: the members of a group of the same detections (one chain's phases), the chain the linker gave first
#: (its prior); defined in the leaf module :mod:`keypose_flow.chain_groups`
SAME_DETECTIONS = _SAME_DETECTIONS


@dataclass
class CandidateSettings:
    """Which candidate chains the initialiser sets up beside the kept one (the ``initializer/interpolate``
    stage's parameter)."""

    candidates: list[str] = param(factory=lambda: ["mirror", "shifted", "shifted_mirror"],
                                  doc="walking: candidate chains also initialised (poses 'candidates'), which "
                                      "the refiner screens on image evidence: 'mirror' (the kept detections "
                                      "with the other leg in front), 'shifted' (the linker's rival chain, "
                                      "half a cycle away), 'shifted_mirror' (the rival's detections with the "
                                      "other leg in front; screened only when the rival wins); [] for none "
                                      "(docs/link.md, 'Candidate chains')")


@dataclass
class ChainSettings:
    """Settings of the choice between candidate chains (the refiner stages' parameters)."""

    chains: bool = param(True, "walking: take the candidate chains of the initialiser (the kept chain, its "
                               "mirror, the linker's rival) through a screening refinement and keep the one "
                               "with the best image evidence (false: refine the kept chain only, the old way)")
    screen_budget: float = param(0.25, "fraction of the refiner's evaluation budget per window spent on "
                                       "screening each candidate", low=0, high=1, low_open=True)
    switch_margin: float = param(0.25, "the linker's rival chain (other detections, other frames) replaces "
                                       "the kept detections only when its screened image evidence is better "
                                       "by at least this many nats per frame (the linker's choice is the "
                                       "prior)", low=0)
    leg_switch_margin: float = param(0.0, "the same detections with the other leg in front (mirror) replace a "
                                          "chain when their image evidence (leg_evidence) is better by at least "
                                          "this many nats per frame: a prior for the linker's leg order (0 since "
                                          "2026-12-18f: the linker cannot tell the legs, and on the stress "
                                          "world's train-trial scenes every value 0-0.1 chose the same; "
                                          "docs/notes/2026-12-18f-refine.md)", low=0)
    ambiguity_margin: float = param(0.1, "warn left_right_ambiguous, and refine and export the runner-up "
                                         "too, when the runner-up (the winner's detections with the other leg "
                                         "in front) scores within this many nats per frame of the winner (or "
                                         "better, when the winner stays for want of leg_switch_margin); 0.1 "
                                         "since 2026-12-18f, on the paired evidence's scale (was 0.15 on the "
                                         "screened one; docs/notes/2026-12-18f-refine.md)", low=0)
    ambiguity_z: float = param(1.0, "also warn left_right_ambiguous when the margin is less than this many "
                                    "standard errors of the per-frame evidence differences (a margin found on "
                                    "few or noisy frames; chosen on the stress world's train-trial scenes: at 2 "
                                    "it fired alone only on a right chain, docs/notes/2026-12-18d-mirrors.md)",
                               low=0)
    rival_warns: bool = param(False, "also warn left_right_ambiguous whenever the linker's rival replaces its "
                                     "kept detections (off: on the stress world's train-trial scenes, with the "
                                     "rival's legs decided among its four phases, it fired only on right "
                                     "chains; docs/notes/2026-12-18c-mirrors.md)")
    cue_agreement: bool = param(True, "also warn left_right_ambiguous when the two image cues disagree on the "
                                      "leg order: the pixel likelihood (colour, silhouette) prefers one leg in "
                                      "front and the edge term (which limb occludes which) the other", )
    phase_candidates: bool = param(True, "walking: also screen a chain's detections taken a quarter cycle on and "
                                         "back (quarter, three_quarter: the kept chain's, always; "
                                         "shifted_quarter, shifted_three_quarter: the rival's, when it wins; the "
                                         "refiner derives them): seen from the front or the back the detector's "
                                         "key phase can be a quarter cycle off, where neither a chain nor its "
                                         "mirror has the legs right")
    phase_switch_margin: float = param(0.1, "a quarter-cycle candidate of a chain's detections replaces the chain "
                                            "when its screened image evidence is better by at least this many "
                                            "nats per frame (chosen on the stress world's train-trial scenes)",
                                       low=0)
    evidence_edge_weight: float = param(8.0, "weight of the edge term in the chain choice's image evidence (nats "
                                             "per frame whose visible contours all lie edge_truncation or more "
                                             "from an image edge of their orientation; the pixel likelihood's "
                                             "weight is 1). Between a chain and its mirror the likelihood "
                                             "(silhouette and colour, alike for both legs) often prefers the "
                                             "wrong legs on side views where the edge term, which sees which "
                                             "limb occludes which, prefers the right ones; chosen on the stress "
                                             "world's train-trial scenes (docs/notes/2026-12-18d-mirrors.md)",
                                        low=0.0, high=100.0)
    leg_evidence: str = param("paired", "how the leg in front is decided between a chain and its mirror: "
                                          "'screened' (the two screened motions' evidence compared as they are) "
                                          "or 'paired' (each screened motion scored again with the other leg in "
                                          "front, phase + 1/2 at the same root, alpha, heading and appearance, "
                                          "the statistic half the sum of the two swaps' differences, so that "
                                          "where each screening put the body and what it fitted to its own "
                                          "legs cancel; it also gives the margin, its z and the cues; the "
                                          "default since 2026-12-18f: docs/notes/2026-12-18f-refine.md)",
                              choices=("screened", "paired"))
    evidence_stride: int = param(2, "score the image evidence on every n-th frame of the common span (the "
                                    "edge maps dominate the cost; neighbouring frames tell the same)", low=1)
    min_common_frames: int = param(10, "a candidate is compared only if it shares this many frames with the "
                                       "kept chain's span", low=2)


@dataclass
class ChainCandidate:
    """One chain of key postures and its initial motion.

    Attributes
    ----------
    name : str
        ``kept``, ``mirror``, ``shifted``, ``shifted_mirror`` or a quarter phase (:data:`PHASE_SHIFTS`).
    frames : ndarray of shape (K,) int
        Its detections' frames, increasing.
    key_phases : ndarray of shape (K,)
        The cycle phase of the posture each detection is taken for, in [0, 1).
    init : InitialMotion
        Its initial motion over the T frames.
    appearance : dict or None
        Its appearance artefact (``hist``, ``space``, ``background_hist``); None: the refiner's input.
    joints : ndarray of shape (T, B, 3) or None
        World joints of its initial poses, metres (what its appearance is learned from).
    frame_kind : ndarray of shape (T,) int8 or None
        Its initial poses' ``frame_kind`` (refined / interpolated / held / extrapolated).
    ground_xy : ndarray of shape (K, 2) or None
        Its detections' ground positions, metres (in ``frames`` order).
    heading : ndarray of shape (K,) or None
        Its detections' hip-line headings, radians.
    key : ndarray of shape (K,) int or None
        Its detections' key postures (the motion model's index).
    """

    name: str
    frames: np.ndarray
    key_phases: np.ndarray
    init: InitialMotion
    appearance: dict | None = None
    joints: np.ndarray | None = None
    frame_kind: np.ndarray | None = None
    ground_xy: np.ndarray | None = None
    heading: np.ndarray | None = None
    key: np.ndarray | None = None

    @property
    def span(self) -> tuple[int, int]:
        """First and last detection frame."""
        return int(self.frames[0]), int(self.frames[-1])


@dataclass
class ChainChoice:
    """The outcome of :func:`choose_chain`.

    Attributes
    ----------
    names : list of str
        The candidates compared, in the order given.
    evidence : ndarray of shape (C,)
        Mean image evidence per frame of each screened candidate over ``span`` (nats per frame, lower is
        better; NaN for a candidate left out).
    per_frame : ndarray of shape (C, n)
        The same per frame of ``span``.
    winner, runner_up : int
        Indices into ``names``: the chain chosen by the two decisions of :func:`choose_chain`, and its
        mirror (without one, the best screened candidate with the other leg in front, ``phase_offset`` ≥
        0.25, else the best other; −1 with a single candidate).
    margin : float
        ``evidence[runner_up] − evidence[winner]`` (negative when the winner stayed against better
        evidence, for want of ``leg_switch_margin``; inf with a single candidate).
    span : (int, int)
        The frames compared (inclusive).
    n_evals : int
        Objective evaluations spent on screening.
    screened : list
        Each candidate's screening :class:`~.windows.TrackRefinement` (None when left out).
    phase_offset : ndarray of shape (C,)
        Median |phase − the winner's phase| of each screened candidate over ``span``, cycles in [0, ½]
        (≈ ½: the other leg in front; NaN for a candidate left out).
    likelihood, edge : ndarray of shape (C,)
        The two parts of ``evidence`` (pixel likelihood −G/N, edge term w_e c), nats per frame.
    cues_disagree : bool
        Between the winner and the runner-up, the likelihood and the edge term prefer different ones.
    cue_check : bool
        Whether :meth:`ambiguous` counts ``cues_disagree`` (``ChainSettings.cue_agreement``).
    margin_z : float
        The margin in standard errors of the per-frame differences runner-up − winner over the frames
        both scored (inf with a single candidate or identical frames; NaN with fewer than 3 frames).
    z_check : float
        :meth:`ambiguous` also fires when ``margin_z`` is below it (``ChainSettings.ambiguity_z``).
    rival_check : bool
        :meth:`ambiguous` also fires when the winner is the linker's rival or its mirror
        (``ChainSettings.rival_warns``).
    phase_margin : float
        The best evidence among the other phases of the winner's detections (a quarter cycle from the
        winner and from its mirror: ``quarter``, ``three_quarter``, or ``kept`` / ``mirror`` when a quarter
        candidate won) minus the winner's, nats per frame (inf when there is none; negative when a quarter
        phase scores better but not by ``phase_switch_margin``). A record, not a warning: on the train-trial
        scenes a warning on it fired only on right chains (docs/notes/2026-12-18c-mirrors.md).
    """

    @property
    def rival_won(self) -> bool:
        """The winner is the linker's rival chain or its mirror (the images moved the detections)."""
        return self.winner_name in ("shifted", "shifted_mirror")

    names: list[str]
    evidence: np.ndarray
    per_frame: np.ndarray
    winner: int
    runner_up: int
    margin: float
    span: tuple[int, int]
    n_evals: int = 0
    screened: list = field(default_factory=list, repr=False)
    phase_offset: np.ndarray | None = None
    likelihood: np.ndarray | None = None
    edge: np.ndarray | None = None
    cues_disagree: bool = False
    cue_check: bool = True
    margin_z: float = float("inf")
    z_check: float = 0.0
    rival_check: bool = False
    phase_margin: float = float("inf")

    @property
    def winner_name(self) -> str:
        return self.names[self.winner]

    @property
    def runner_up_name(self) -> str:
        return self.names[self.runner_up] if self.runner_up >= 0 else ""

    def ambiguous(self, margin: float) -> bool:
        """The runner-up's evidence is within ``margin`` of the winner's, or the two image cues disagree
        on which of them is right (with ``cue_check``)."""
        if self.runner_up < 0:
            return False
        noisy = not (self.margin_z >= self.z_check)            # NaN (too few frames) counts as noisy
        return (bool(self.margin < margin) or (self.cue_check and self.cues_disagree) or noisy
                or (self.rival_check and self.rival_won))


def candidate_names(names) -> list[str]:
    """``kept`` followed by the requested candidates, checked (misuse raises naming the fix)."""
    out = ["kept"]
    for n in names:
        if n not in CANDIDATES:
            raise ValueError(f"candidate chains: unknown candidate {n!r}; use some of {list(CANDIDATES[1:])}")
        if n not in out:
            out.append(n)
    return out


def mirror_frame_heading(frame_heading: np.ndarray, hip_heading: np.ndarray) -> np.ndarray:
    """Frame headings (K,) of the mirror chain, radians.

    The linker turns the detector's hip-line heading into the model's frame heading by removing the
    key posture's hip twist ``o = hip − frame``. Half a cycle later the pelvis twists the other way
    (−o), so the same hip line belongs to the frame heading ``hip + o = frame + 2 o``.
    """
    fh, hip = np.asarray(frame_heading, float), np.asarray(hip_heading, float)
    o = np.angle(np.exp(1j * (hip - fh)))
    return fh + 2.0 * o


def hip_twist(model, phase: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The hip line's heading relative to the model's frame heading at each phase, radians (the pelvis
    swings by ±5-10° about the direction of travel over a cycle).

    Parameters
    ----------
    model : MotionModel
    phase : ndarray of shape (n,)
        Cycles.
    alpha : ndarray of shape (n, m)

    Returns
    -------
    ndarray of shape (n,)
    """
    from ..evaluation import heading_from_markers
    from ..mocap import MARKER_NAMES

    phase = np.asarray(phase, float).reshape(-1)
    n = len(phase)
    m = model.markers(phase, np.asarray(alpha, float).reshape(n, -1), np.zeros((n, 2)), np.zeros(n))
    return np.asarray(heading_from_markers(np.asarray(m, float), list(MARKER_NAMES)), float)


def swapped_legs(model, phase: np.ndarray, alpha: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same motion with the other leg in front: phase + ½, the frame heading corrected per frame so that
    the hip line keeps its direction (the pelvis twists the other way half a cycle on); the root and α stay.

    Parameters
    ----------
    model : MotionModel or None
        None (a model without ``markers``): no heading correction.
    phase, alpha, heading : ndarrays of shape (T,), (T, m), (T,)
        Cycles, the model's coefficients, radians (NaN frames stay NaN).

    Returns
    -------
    phase, heading : ndarrays of shape (T,)
    """
    phase = np.asarray(phase, float)
    heading = np.asarray(heading, float)
    if model is None or not hasattr(model, "markers"):
        return phase + 0.5, heading.copy()
    alpha = np.asarray(alpha, float).reshape(len(phase), -1)
    ok = np.isfinite(phase) & np.isfinite(alpha).all(axis=1)
    corr = np.zeros(len(phase))
    if ok.any():
        corr[ok] = hip_twist(model, phase[ok], alpha[ok]) - hip_twist(model, phase[ok] + 0.5, alpha[ok])
    return phase + 0.5, heading + corr


def phase_shifted(cand: ChainCandidate, model, delta: float, name: str, body_scale: float = 1.0) -> ChainCandidate:
    """The same detections taken ``delta`` cycles further on: every key phase + ``delta``, the same ground
    positions and α, the frame heading corrected for the hip line's twist at the new phase.

    The linker turns a detection's hip-line heading ``h`` into the frame heading ``h − o(φ)`` of the
    posture it is taken for (``o`` the model's :func:`hip_twist` at key phase ``φ``); taken for the
    posture at ``φ + delta`` the same hip line belongs to the frame heading ``h − o(φ + delta)``, i.e.
    the chain's heading plus the circular mean over its detections of ``o(φ) − o(φ + delta)``.

    Parameters
    ----------
    cand : ChainCandidate
        With ``init`` (the refiner's initial motion of the chain).
    model : MotionModel
    delta : float
        Cycles (``PHASE_SHIFTS``).
    name : str
        The new candidate's name.
    body_scale : float
        The poses' body scale (its initial ``joints``, from which its appearance is learned).

    Returns
    -------
    ChainCandidate
    """
    ini = cand.init
    fr = np.asarray(cand.frames, np.int64)
    kp = np.asarray(cand.key_phases, float)
    al = np.asarray(ini.alpha, float)[fr]
    corr = hip_twist(model, kp, al) - hip_twist(model, kp + delta, al)
    corr = float(np.angle(np.mean(np.exp(1j * corr)))) if len(corr) else 0.0
    init = dataclasses.replace(ini, phase=np.asarray(ini.phase, float) + delta,
                               heading=np.asarray(ini.heading, float) + corr)
    joints = model_joints(model, init.phase, init.alpha, init.root_xy, init.heading, body_scale)
    return ChainCandidate(name, fr, np.mod(kp + delta, 1.0), init, joints=joints, frame_kind=cand.frame_kind,
                          ground_xy=cand.ground_xy, heading=cand.heading, key=cand.key)


def reduced_options(options, fraction: float):
    """A copy of optimiser options (``NelderMeadOptions``/``ParticleOptions`` or a stage's Params with
    them) with the evaluation budget per window scaled by ``fraction`` (``maxfev``; particles: the
    layers, at least 2)."""
    if not 0 < fraction <= 1:
        raise ValueError(f"reduced_options: fraction must be in (0, 1], got {fraction}")
    changes = {}
    if hasattr(options, "maxfev"):
        changes["maxfev"] = max(int(round(options.maxfev * fraction)), 10)
    if hasattr(options, "n_layers"):
        changes["n_layers"] = max(int(round(options.n_layers * fraction)), 2)
    return dataclasses.replace(options, **changes) if changes and dataclasses.is_dataclass(options) else options


def common_span(candidates: list[ChainCandidate], min_frames: int) -> tuple[tuple[int, int], list[bool]]:
    """The frames every usable candidate covers between its first and last detection, and which
    candidates are usable (the first, ``kept``, always is; another only when its span shares at least
    ``min_frames`` frames with the span so far)."""
    a, b = candidates[0].span
    use = [True]
    for c in candidates[1:]:
        ca, cb = c.span
        lo, hi = max(a, ca), min(b, cb)
        ok = len(c.frames) >= 2 and hi - lo + 1 >= min_frames
        use.append(ok)
        if ok:
            a, b = lo, hi
    return (a, b), use


def sequence_evidence(data, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray, heading: np.ndarray,
                      span: tuple[int, int], settings, body_pixels: float | None = None, stride: int = 1,
                      parts: bool = False):
    """Image evidence of a motion on the frames ``span`` (lower is better), by
    :func:`keypose_flow.refine.evidence.image_evidence`: per frame ``−G_t / N + w_e c_t``, the pixel
    likelihood gain of the rendered body over the all-background explanation (the objective's likelihood
    term) plus the edge term (oriented chamfer of the visible contours, internal occluding contours
    included, against the frame's edges: what tells the near leg from the far one).

    Parameters
    ----------
    data : TrackData
        Models, cameras, frames, appearance (``hist``, ``space``, ``background_hist``), backgrounds,
        ``body_scale``.
    phase, alpha, root_xy, heading : ndarrays of shape (T,), (T, m), (T, 2), (T,)
        The motion (the model's ground reference point, radians).
    span : (int, int)
        First and last frame scored (inclusive).
    settings : RefineSettings
        ``stride``, ``sigma``, ``outlier`` of the likelihood, and the edge term's weight
        ``evidence_edge_weight`` (:class:`ChainSettings`; without it
        :class:`~keypose_flow.refine.evidence.EvidenceSettings`' default); the edge term's other settings
        are ``EvidenceSettings``' defaults.
    body_pixels : float, optional
        N (full-resolution pixels), to share one scale between candidates; default: this motion's own
        mean over the span.
    stride : int
        Score every ``stride``-th frame of the span (from its first); the others are NaN.
    parts : bool
        Also return the likelihood and edge parts per frame.

    Returns
    -------
    per_frame : ndarray of shape (n,)
        Nats per frame of the span (NaN on the frames not scored).
    body_pixels : float
        The N used.
    likelihood, edge : ndarrays of shape (n,)
        With ``parts``: ``−G_t / N`` and ``w_e c_t`` (their sum is ``per_frame``).
    """
    from .evidence import EvidenceSettings, image_evidence

    a, b = int(span[0]), int(span[1])
    sl = slice(a, b + 1)
    scale = float(getattr(data, "body_scale", 1.0))
    joints = model_joints(data.model, phase[sl], alpha[sl], root_xy[sl], heading[sl], scale)
    w_e = getattr(settings, "evidence_edge_weight", None)
    ev_settings = EvidenceSettings(stride=settings.stride, sigma=settings.sigma, outlier=settings.outlier,
                                   **({} if w_e is None else {"edge_weight": float(w_e)}))
    ev = image_evidence(joints, data.frames[sl], list(data.cameras[sl]), data.body, data.hist, data.space,
                        background_hist=data.background_hist,
                        backgrounds=None if data.backgrounds is None else data.backgrounds[sl],
                        valid=np.arange(b - a + 1) % max(int(stride), 1) == 0, settings=ev_settings,
                        body_scale=scale, body_pixels=body_pixels)
    if parts:
        return ev.per_frame, float(ev.body_pixels), ev.likelihood, ev.edge
    return ev.per_frame, float(ev.body_pixels)


def choose_chain(data_of, candidates: list[ChainCandidate], settings, options, chain: ChainSettings
                 ) -> ChainChoice:
    """Screen the candidates and pick the chain of detections, then the leg in front, on image evidence.

    Two decisions, each between motions that differ only in what it decides:

    1. **Which leg is in front** is decided among a chain's phases (:data:`SAME_DETECTIONS`: the same
       detections, the same frames and positions, every key phase + ½, + ¼, + ¾): its mirror replaces the
       chain when its evidence is better by ``leg_switch_margin``, a quarter phase by
       ``phase_switch_margin``; of those that do, the best. Across chains of other frames (the linker's rival
       sits a quarter to half a cycle away) the evidence also measures where the body stands, so it does
       not tell the legs: on the stress world the rival won by 0.4–3 nats per frame with the legs at
       chance (docs/notes/2026-12-18b-mirrors.md).
    2. **Which detections**: the linker's rival (``shifted``) replaces the kept detections (the better of
       ``kept`` / ``mirror`` / quarters) when its evidence is better by ``switch_margin``; then its own
       phases (``shifted_mirror``, ``shifted_quarter``, ``shifted_three_quarter``, screened only now)
       decide its legs as in 1.

    The runner-up is the winner's mirror (the other leg in front on the same detections; without one the
    best candidate half a cycle from the winner's phase), the margin its evidence minus the winner's, and
    ``cues_disagree`` says whether the pixel likelihood and the edge term prefer different members of the
    pair.

    Parameters
    ----------
    data_of : callable
        ``data_of(candidate) -> TrackData`` (the candidate's appearance in ``hist`` etc.).
    candidates : list of ChainCandidate
        ``kept`` first.
    settings : RefineSettings
    options : NelderMeadOptions or ParticleOptions
        The refiner's; the screening spends ``chain.screen_budget`` of its budget per window.
    chain : ChainSettings

    Returns
    -------
    ChainChoice
        Ties go to the earlier candidate (the kept chain first); a candidate never screened has NaN
        evidence.
    """
    from .windows import refine_track, track_windows

    if not candidates or candidates[0].name != "kept":
        raise ValueError("choose_chain: the first candidate must be the kept chain")
    span, use = common_span(candidates, chain.min_common_frames)
    opts = reduced_options(options, chain.screen_budget)
    C = len(candidates)
    n = span[1] - span[0] + 1
    per_frame = np.full((C, n), np.nan)
    lik = np.full((C, n), np.nan)
    edg = np.full((C, n), np.nan)
    screened: list = [None] * C
    state = {"evals": 0, "N": None}
    index = {c.name: i for i, c in enumerate(candidates)}
    # objective (#18): the candidates screened whatever the choice, refined side by side on the cores
    from .screen_parallel import refine_candidates
    first = [i for i, c in enumerate(candidates) if use[i] and c.name in RECORDED]
    early = dict(zip(first, refine_candidates(data_of, [candidates[i] for i in first], settings, opts)))

    def screen(i: int) -> float:
        """Screen candidate i (once) and return its mean evidence (NaN: left out or nothing scored)."""
        if not use[i]:
            return float("nan")
        if screened[i] is None:
            c = candidates[i]
            data = data_of(c)
            res = early.pop(i, None) or refine_track(data, c.init, track_windows(c.frames, c.key_phases, True),
                                                     settings, opts)
            screened[i] = res
            state["evals"] += int(res.n_evals)
            per_frame[i], state["N"], lik[i], edg[i] = sequence_evidence(
                data, res.phase, res.alpha, res.root_xy, res.heading, span, settings, body_pixels=state["N"],
                stride=chain.evidence_stride, parts=True)
        return float(np.nanmean(per_frame[i])) if np.isfinite(per_frame[i]).any() else float("nan")

    def better(a: int, b: int, by: float) -> bool:
        """Candidate b's evidence beats a's by ``by`` or more, and strictly (a tie keeps a, also with ``by``
        0; a NaN never wins)."""
        ea, eb = screen(a), screen(b)
        return bool(np.isfinite(eb) and (not np.isfinite(ea) or (ea - eb >= by and ea > eb)))

    paired_legs = getattr(chain, "leg_evidence", "screened") == "paired"
    swap = np.full((3, C, n), np.nan)                 # per frame: evidence, likelihood, edge of the swaps

    def swapped(i: int) -> None:
        """Score candidate i's screened motion again with the other leg in front (once)."""
        if screen(i) != screen(i) or np.isfinite(swap[0, i]).any():
            return
        res, data = screened[i], data_of(candidates[i])
        phase, heading = swapped_legs(getattr(data, "model", None), res.phase, res.alpha, res.heading)
        swap[0, i], _, swap[1, i], swap[2, i] = sequence_evidence(
            data, phase, res.alpha, res.root_xy, heading, span, settings, body_pixels=state["N"],
            stride=chain.evidence_stride, parts=True)

    def paired(a: int, b: int) -> np.ndarray:
        """Per frame (3, n): how much better a's leg order explains the images than b's (b: a's mirror),
        evidence, likelihood and edge parts: half the sum of (a swapped − a) and (b − b swapped)."""
        swapped(a)
        swapped(b)
        mine = np.stack([per_frame, lik, edg])
        return 0.5 * ((swap[:, a] - mine[:, a]) + (mine[:, b] - swap[:, b]))

    def leg_margin(a: int, b: int) -> float:
        """Mean paired advantage of a's leg order over its mirror b's, nats per frame (NaN: not scored)."""
        d = paired(a, b)[0]
        return float(np.nanmean(d)) if np.isfinite(d).any() else float("nan")

    def mirror_of(i: int) -> int:
        j = index.get(MIRROR_OF.get(candidates[i].name, ""), -1)
        return j if j >= 0 and use[j] else -1

    def group(i: int) -> list[int]:
        """The other candidates of candidate i's detections (its mirror and the quarter-cycle phases)."""
        name = candidates[i].name
        names = next((g for g in SAME_DETECTIONS.values() if name in g), (name, MIRROR_OF.get(name, "")))
        return [index[n] for n in names if n in index and index[n] != i and use[index[n]]]

    def legs(i: int) -> int:
        """The best of candidate i and the other phases of its detections: i itself unless another beats it
        by leg_switch_margin (its mirror) or phase_switch_margin (a quarter cycle on or back)."""
        if paired_legs:
            return paired_phases(i)
        best = i
        for j in group(i):
            by = chain.leg_switch_margin if MIRROR_OF.get(candidates[i].name) == candidates[j].name else \
                float(getattr(chain, "phase_switch_margin", chain.leg_switch_margin))
            if better(i, j, by) and (best == i or screen(j) < screen(best)):
                best = j
        return best

    def pair_winner(i: int) -> int:
        """Of candidate i and its mirror, the leg order the paired evidence prefers (i unless the mirror's is
        better by leg_switch_margin)."""
        j = mirror_of(i)
        if j < 0 or not np.isfinite(screen(i)) or not np.isfinite(screen(j)):
            return i if np.isfinite(screen(i)) or j < 0 or not np.isfinite(screen(j)) else j
        m = leg_margin(i, j)
        return j if np.isfinite(m) and -m >= chain.leg_switch_margin and m < 0 else i   # a tie keeps i

    def paired_phases(i: int) -> int:
        """leg_evidence 'paired': the leg order of candidate i's detections decided by the paired evidence
        between i and its mirror; then a quarter-cycle pair (its own leg order decided alike, without a
        margin) replaces it when its screened evidence is better by phase_switch_margin."""
        best = pair_winner(i)
        quarters = [j for j in group(i) if j != mirror_of(i)]
        seen_q: set[int] = set()
        for q in quarters:
            if q in seen_q:
                continue
            mq = mirror_of(q)
            seen_q.update({q, mq})
            qb = q
            if mq >= 0 and np.isfinite(screen(q)) and np.isfinite(screen(mq)):
                m = leg_margin(q, mq)
                qb = mq if np.isfinite(m) and m < 0 else q
            if better(best, qb, float(getattr(chain, "phase_switch_margin", chain.leg_switch_margin))):
                best = qb
        return best

    winner = legs(0)
    rival = index.get("shifted", -1)
    if rival >= 0 and use[rival] and better(winner, rival, chain.switch_margin):
        winner = legs(rival)
    for name in RECORDED:  # scored for the record
        if name in index:
            screen(index[name])
    evidence = np.array([float(np.nanmean(per_frame[i])) if np.isfinite(per_frame[i]).any() else np.nan
                         for i in range(C)])
    sl = slice(span[0], span[1] + 1)
    offset = np.full(C, np.nan)
    for i in range(C):
        if screened[i] is not None and screened[winner] is not None:
            d = np.mod(screened[i].phase[sl] - screened[winner].phase[sl] + 0.5, 1.0) - 0.5
            offset[i] = float(np.median(np.abs(d)))
    # the runner-up: the winner's mirror (the other leg in front on the same detections); without one the
    # best screened candidate half a cycle from the winner, else the best other one
    mate = index.get(MIRROR_OF.get(candidates[winner].name, ""), -1)
    if mate >= 0 and np.isfinite(evidence[mate]):
        runner = mate
    else:
        order = [i for i in np.argsort(np.where(np.isfinite(evidence), evidence, np.inf), kind="stable")
                 if np.isfinite(evidence[i]) and i != winner]
        other = [i for i in order if offset[i] >= 0.25] or order
        runner = other[0] if other else -1
    margin = float(evidence[runner] - evidence[winner]) if runner >= 0 else float("inf")
    leg_pair = paired_legs and runner >= 0 and runner == mate and np.isfinite(leg_margin(winner, runner))
    if leg_pair:                         # the margin, the cues and the noise of the paired evidence
        margin = leg_margin(winner, runner)
    mean = lambda x, i: float(np.nanmean(x[i])) if np.isfinite(x[i]).any() else float("nan")  # noqa: E731
    L = np.array([mean(lik, i) for i in range(C)])
    E = np.array([mean(edg, i) for i in range(C)])
    disagree = False
    if leg_pair:
        pw = paired(winner, runner)
        dl, de = float(np.nanmean(pw[1])), float(np.nanmean(pw[2]))
        disagree = bool(dl * de < 0)                 # one cue prefers the winner's legs, the other the mirror's
    elif runner >= 0 and np.isfinite(L[[winner, runner]]).all() and np.isfinite(E[[winner, runner]]).all():
        dl, de = L[runner] - L[winner], E[runner] - E[winner]
        disagree = bool(dl * de < 0)                 # one cue prefers the winner, the other the runner-up
    # the other phases of the winner's detections (a quarter cycle from both the winner and its mirror)
    others = [i for i in (group(winner) if screened[winner] is not None else []) if i != runner
              and np.isfinite(evidence[i])]
    phase_margin = float(min(evidence[i] for i in others) - evidence[winner]) if others else float("inf")
    z = float("inf")
    if runner >= 0:
        dd = paired(winner, runner)[0] if leg_pair else per_frame[runner] - per_frame[winner]
        dd = dd[np.isfinite(dd)]
        sd = float(np.std(dd, ddof=1)) if len(dd) >= 3 else float("nan")
        z = float("nan") if len(dd) < 3 else (margin / (sd / np.sqrt(len(dd))) if sd > 0 else
                                               (float("inf") if margin > 0 else 0.0))
    return ChainChoice(names=[c.name for c in candidates], evidence=evidence, per_frame=per_frame,
                       winner=int(winner), runner_up=int(runner), margin=margin, span=span, n_evals=state["evals"],
                       screened=screened, phase_offset=offset, likelihood=L, edge=E, cues_disagree=disagree,
                       cue_check=bool(getattr(chain, "cue_agreement", True)), margin_z=z,
                       z_check=float(getattr(chain, "ambiguity_z", 0.0)),
                       rival_check=bool(getattr(chain, "rival_warns", False)), phase_margin=phase_margin)


def chain_key_postures(cand: ChainCandidate, model_key_phases: np.ndarray, phase: np.ndarray,
                       root_pos: np.ndarray, hip_heading: np.ndarray, valid: np.ndarray) -> dict:
    """Where a chain puts its key postures (the ``chain_keys`` of the refined poses: what the contact
    sheet, trajectory and evaluation show of the chain refined).

    A detection taken for a key posture (its key phase is the model's: ``kept``, ``shifted``) is one;
    a detection taken for the posture half a cycle away (``mirror``: the same image, the other leg in
    front) puts the key posture where the refined phase next reaches the key's phase — within one
    cycle after the detection, else before it — at the refined root there.

    Parameters
    ----------
    cand : ChainCandidate
        With ``frames``, ``key_phases`` and, when known, its detections' ``ground_xy``, ``heading`` and
        ``key`` (otherwise the refined root / ``hip_heading`` at the frames, key 0).
    model_key_phases : ndarray of shape (P,)
        The motion model's key phases.
    phase : ndarray of shape (T,)
        The refined phase, cycles.
    root_pos : ndarray of shape (T, 3)
        The refined root, world metres.
    hip_heading : ndarray of shape (T,)
        The refined hip-line heading, radians.
    valid : ndarray of shape (T,) bool

    Returns
    -------
    dict
        ``frame (K',) int``, ``ground_xy (K', 2)``, ``heading (K',)``, ``key (K',) int`` — increasing
        frames, one per detection (duplicates dropped).
    """
    kp = np.asarray(model_key_phases, float)
    fr = np.asarray(cand.frames, np.int64)
    K = len(fr)
    key = np.zeros(K, np.int64) if cand.key is None else np.asarray(cand.key, np.int64)
    xy = np.asarray(root_pos, float)[fr, :2] if cand.ground_xy is None else np.asarray(cand.ground_xy, float)
    hd = np.asarray(hip_heading, float)[fr] if cand.heading is None else np.asarray(cand.heading, float)
    ph = np.asarray(phase, float)
    valid = np.asarray(valid, bool)
    T = len(ph)
    d_key = np.mod(np.asarray(cand.key_phases, float) - kp[np.clip(key, 0, len(kp) - 1)] + 0.5, 1.0) - 0.5
    if K == 0 or np.all(np.abs(d_key) < 0.25):
        return {"frame": fr, "ground_xy": xy, "heading": hd, "key": key}
    ok = valid & np.isfinite(ph)
    rate = np.diff(ph)[ok[1:] & ok[:-1]]
    cycle = int(np.clip(round(1.0 / max(float(np.median(np.abs(rate))) if len(rate) else 0.0, 1e-3)), 2, T))
    out_f, out_xy, out_h, out_k = [], [], [], []
    for i in range(K):
        f, k = int(fr[i]), int(key[i])
        if abs(d_key[i]) < 0.25:           # taken for the key posture itself
            out_f.append(f); out_xy.append(xy[i]); out_h.append(hd[i]); out_k.append(k)
            continue
        best = None
        for lo, hi in ((f + 1, min(f + cycle, T - 1)), (max(f - cycle, 0), f - 1)):
            t = np.arange(lo, hi + 1)
            t = t[ok[t]] if len(t) else t
            if len(t):
                d = np.abs(np.mod(ph[t] - kp[k] + 0.5, 1.0) - 0.5)
                if d.min() <= 1.5 / cycle:       # the phase passes the key's there (not just the range's end)
                    best = int(t[np.argmin(d)])
                    break
        if best is None:
            continue
        out_f.append(best); out_xy.append(np.asarray(root_pos, float)[best, :2])
        out_h.append(float(np.asarray(hip_heading, float)[best])); out_k.append(k)
    f = np.asarray(out_f, np.int64)
    order = np.argsort(f, kind="stable")
    f = f[order]
    keep = np.r_[True, np.diff(f) > 0] if len(f) else np.zeros(0, bool)
    return {"frame": f[keep], "ground_xy": np.asarray(out_xy, float).reshape(-1, 2)[order][keep],
            "heading": np.asarray(out_h, float)[order][keep], "key": np.asarray(out_k, np.int64)[order][keep]}
