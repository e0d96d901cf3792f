"""The paper's dynamic programme linking sparse key-posture detections (Section IV-A, Eq. 11–15, Fig. 6).

State (X, Y, O): a cell of a ground grid and one of eight headings. A key posture recurs once per walking
cycle, so a transition skips Nc ± Δt frames (scaled with the fps) and the predecessor lies on a ring of
radius dc = v Nc / 25 *behind* the heading, for the same heading and its two neighbours (±45°): a
Gaussian of the radial deviation (σ = Δdc) times a Gaussian of the angle between the displacement and the
heading (σ = Δφ), times the heading-change probability. The emission is the detector's b ∝ 1/d.

Only states that carry a detection hypothesis need to be represented: a path through a cycle without a
detection is the same as a transition that skips two or three cycles (ring of radius 2 dc or 3 dc,
window 2 Nc or 3 Nc), which we allow with a miss penalty per skipped cycle. Every hypothesis is expanded
into several heading hypotheses (its own, and optional offsets such as the mirrored direction, with a
prior penalty). The programme is vectorised over states: for each frame with hypotheses, the scores of
all its states are computed at once from all states of the frames that may precede it.

Objective of a path s_1 … s_n (log units, maximised)::

    Σ_i [w log(b_i / b_ref) + log p(offset_i)] + Σ_i log T(s_i -> s_{i+1})
        − miss_penalty [⌊(f_1 − e) / Nc⌋ + ⌊(T − 1 − e − f_n) / Nc⌋]

with log T = −½((|d| − c dc)/(c Δdc))² − ½(angle/Δφ)² − ½((Δf − c Nc)/(σ_f √c))² + log p(ΔO)
− (c − 1) miss_penalty, c the number of cycles the transition spans (1 … max_cycles), Δf the frame gap,
T the number of frames and e = 1 the first frame a spatio-temporal template can fire on.

Every path is charged for the key postures it does not explain — the cycles a transition skips and
the whole cycles before its first and after its last detection — and nothing is paid per retained
detection (``reward_per="cycle"``). The first version paid a ``reward`` per retained detection
(``reward_per="detection"``, kept as an ablation): a path that fitted one more detection into the video
won by that reward alone. On a side view, where the left-leg-forward and right-leg-forward silhouettes
are mirror images, the chain half a cycle off (the mirror posture) won whenever its phase let it fit one
more detection between the first and last frames (05_01, every seed), and a shorter Nc let a path hop
through look-alike frames (default walking scene: precision 0.62 at Nc = 30, 0.33 at Nc = 27). What
decides between paths now is the evidence: the scores relative to ``b_ref`` (``score_reference``: the
``score_quantile`` of the per-frame best scores, a typical *good* detection, weighted by w, so a weak
look-alike costs more than the miss it would avoid) and the transitions.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from keypose_flow.linking.common import Track, wrap_angle
from keypose_flow.linking.timing import refine_key_times
from keypose_flow.params import param

__all__ = ["ViterbiParams", "link_viterbi", "rival_chain", "transition_logp"]


@dataclass
class ViterbiParams:
    """Constants of the linking programme: the ``linker/viterbi`` stage's parameters (the stage adds
    ``ambiguity_margin`` and ``cycle_from_model``). Angles are given in degrees (``*_deg``); the
    ``angle_sigma`` and ``heading_offsets`` properties give radians.

    Attributes
    ----------
    cycle_frames : float
        Nc, frames between two occurrences of a key posture at ``reference_fps``.
    cycle_tolerance : float
        Δt, frames at ``reference_fps``.
    reference_fps : float
        The fps at which ``cycle_frames`` and ``cycle_tolerance`` are given (25 in the paper).
    speed : float
        v, walking speed, m/s (dc = v Nc / reference_fps).
    ring_sigma : float
        Δdc, allowed radial deviation from the ring for one cycle, metres.
    angle_sigma_deg : float
        Δφ, angular tolerance between the displacement and the heading, degrees (``angle_sigma``:
        radians).
    heading_bins : int
        Number of discrete headings O (eight in the paper).
    p_same_heading : float
        Probability of keeping the heading bin over one cycle (the two neighbours share the rest).
    max_cycles : int
        Longest transition, in cycles (missed detections bridged).
    miss_penalty : float
        Log penalty per skipped cycle.
    reward : float
        Log reward of every retained detection, only with ``reward_per="detection"`` (per cycle, every
        path is charged ``miss_penalty`` for each key posture it leaves unexplained instead).
    score_weight : float
        w, weight of log(b / median b).
    heading_offsets_deg : list of float
        Heading hypotheses per detection, degrees relative to the detector's heading
        (``heading_offsets``: radians).
    heading_offset_logp : list of float
        Log prior of each offset.
    grid_cell : float
        Ground grid cell, metres (state positions are cell centres).
    key_phases : list of float
        Phase in the cycle of each key posture (index = hypothesis ``key``); empty: evenly spaced.
    max_per_frame : int
        Hypotheses kept per frame (the strongest), 0 for all.
    gap_sigma : float
        Within the window Nc ± Δt, a Gaussian of the frame gap around c Nc with this deviation (frames
        at ``reference_fps``; 0: flat window). Without it the per-detection reward favours paths that
        hop at the shortest allowed gap through postures that merely look like the key posture.
    reward_per : {'cycle', 'detection'}
        'cycle': charge ``miss_penalty`` for every cycle the path leaves unexplained (skipped by a
        transition, or whole cycles before the first / after the last detection); 'detection': pay
        ``reward`` per retained detection (the first version, kept as an ablation).
    score_reference : {'quantile', 'median'}
        b_ref of the emission: the ``score_quantile`` of the per-frame best scores, or the median of
        all candidate scores (the first version).
    score_quantile : float
        Quantile of the per-frame best scores used as b_ref (0–1).
    edge_frames : int
        Hypotheses this close to the first or last frame are ignored (the spatio-temporal templates'
        t−1 / t+1 slots fall outside the video there); also the frames at each end where a path is not
        charged for a missed key posture.
    motion_heading_weight : float
        The retained headings move this fraction of the way (circular) from the detector's heading — a
        template view, quantised to 45° — towards the direction of travel between the neighbouring retained
        detections (0: the detector's heading). On the walking eval scenes 0.6 took the mean heading error
        of the retained detections from 5.3° to 4.0° and the largest from 50° to 18°.
    cycle_from_path : bool
        After a first pass, measure the path's own period and distance per cycle (Σ gaps / Σ cycles and
        Σ distances / Σ cycles) and, when the period is ``cycle_refit_min`` frames or more (at
        ``reference_fps``) from Nc, link once more with those as Nc and dc. The paper's Nc = 30 is for
        5 km/h adults; the synthetic detection sets cycle in 28 frames, the eval subjects in 30–31 and the
        default scene in 26, and the edge counts ⌊(gap − e) / Nc⌋ depend on it.
    cycle_refit_min : float
        See ``cycle_from_path``.
    edge_count : {'floor', 'soft'}
        How the key postures before the first / after the last detection are counted
        (:func:`_edge_misses`): 'floor' ⌊(gap − e) / Nc⌋, 'soft' their expected number under the gap
        model. 'soft' retained more true detections at the ends of the synthetic detection sets and
        also look-alikes at the ends of the chamfer detector's output (docs/link.md).
    timing_window : float
        Half-width, frames at ``reference_fps``, of the response peak whose centroid gives each retained
        detection's frame and position (:func:`keypose_flow.linking.timing.refine_key_times`; 0: the
        retained hypothesis' own frame).
    """

    cycle_frames: float = param(30.0, "Nc: frames per key-posture cycle at reference_fps", low=0, low_open=True)
    cycle_tolerance: float = param(10.0, "Δt: frames at reference_fps", low=0)
    reference_fps: float = param(25.0, "fps at which cycle_frames and cycle_tolerance are given", low=0,
                                 low_open=True)
    speed: float = param(5.0 / 3.6, "v: walking speed, m/s (dc = v Nc / reference_fps)", low=0)
    ring_sigma: float = param(0.4, "Δdc: radial deviation from the ring per cycle, m", low=0, low_open=True)
    angle_sigma_deg: float = param(20.0, "Δφ: angle between displacement and heading, degrees", low=0,
                                   low_open=True)
    heading_bins: int = param(8, "discrete headings O", low=1)
    p_same_heading: float = param(0.6, "probability of keeping the heading bin over a cycle", low=0, high=1)
    max_cycles: int = param(3, "longest transition in cycles (bridges missed detections)", low=1)
    miss_penalty: float = param(6.0, "log penalty per key posture a path leaves unexplained (a skipped cycle, "
                                     "or a whole cycle before its first / after its last detection)")
    reward: float = param(4.0, "log reward per retained detection (only with reward_per: detection)")
    score_weight: float = param(5.0, "w, weight of log(b / b_ref)")
    heading_offsets_deg: list[float] = param(factory=lambda: [0.0, 180.0],
                                             doc="heading hypotheses per detection, degrees from the detector's")
    heading_offset_logp: list[float] = param(factory=lambda: [0.0, -3.0], doc="log prior of each heading offset")
    grid_cell: float = param(0.1, "ground grid cell, m", low=0, low_open=True)
    key_phases: list[float] = param(factory=list, doc="cycle phase of each key posture (empty: evenly spaced)")
    max_per_frame: int = param(20, "strongest hypotheses per frame considered (0: all)", low=0)
    gap_sigma: float = param(5.0, "Gaussian on the frame gap around c Nc inside the window, frames at "
                                  "reference_fps (0: flat window)", low=0)
    reward_per: str = param("cycle", "'cycle': miss_penalty per unexplained key posture; 'detection': the "
                                     "first version's reward per retained detection (an ablation)",
                            choices=("cycle", "detection"))
    score_reference: str = param("quantile", "b_ref: the score_quantile of the per-frame best scores, or "
                                             "the median candidate score (first version)",
                                 choices=("quantile", "median"))
    score_quantile: float = param(0.5, "quantile of the per-frame best scores used as b_ref", low=0, high=1)
    edge_frames: int = param(1, "hypotheses this close to either end are ignored (the templates' t-1 / t+1 "
                                "slots fall outside the video)", low=0)
    motion_heading_weight: float = param(0.6, "retained headings move this fraction of the way from the "
                                              "detector's to the direction of travel (0: the detector's)",
                                         low=0, high=1)
    timing_window: float = param(5.0, "half-width (frames at reference_fps) of the response peak whose "
                                      "centroid gives a retained detection's frame and position (0: off)", low=0)
    cycle_from_path: bool = param(True, "re-link once with Nc and dc measured on the first pass's path when Nc "
                                        "is off by cycle_refit_min or more")
    edge_count: str = param("floor", "key postures a path is charged for before its first / after its last "
                                     "detection: 'floor' ⌊(gap − e) / Nc⌋, or 'soft', the expected count",
                            choices=("floor", "soft"))
    cycle_refit_min: float = param(1.0, "smallest Nc correction (frames at reference_fps) that triggers the "
                                        "second pass", low=0)

    @property
    def angle_sigma(self) -> float:
        """Δφ in radians."""
        return np.deg2rad(self.angle_sigma_deg)

    @property
    def heading_offsets(self) -> np.ndarray:
        """The heading offsets in radians, (n_off,)."""
        return np.deg2rad(np.asarray(self.heading_offsets_deg, float))


def _cycles_between(dframe: np.ndarray, kphase_a: np.ndarray, kphase_b: np.ndarray, Nc: float, Dt: float,
                    max_cycles: int) -> np.ndarray:
    """Cycles c spanned by a transition (NaN when the frame gap fits no window).

    The windows are c Nc ± Δt √c around the expected gap, c = k + ((φ_b − φ_a) mod 1).
    """
    frac = np.mod(kphase_b - kphase_a, 1.0)
    best = np.full(np.broadcast(dframe, frac).shape, np.nan)
    for k in range(max_cycles + 1):
        c = k + frac
        ok = (c > 1e-6) & (c <= max_cycles + 1e-6) & (np.abs(dframe - c * Nc) <= Dt * np.sqrt(np.maximum(c, 1)))
        best = np.where(ok & np.isnan(best), c, best)
    return best


def _key_phases(key: np.ndarray, p: ViterbiParams) -> np.ndarray:
    """Cycle phase of every key posture: ``p.key_phases``, or evenly spaced over the keys in ``key``."""
    n_keys = int(key.max()) + 1 if len(key) else 1
    return np.asarray(p.key_phases, float) if len(p.key_phases) else np.arange(n_keys) / n_keys


def _edge_misses(gap: np.ndarray, Nc: float, edge: int = 1, sigma: float = 0.0, max_cycles: int = 50
                 ) -> np.ndarray:
    """Key postures a path missed at an end of the video, for ``gap`` frames between the path's end
    detection and the border and ``edge`` frames at the border that no spatio-temporal template covers.

    With ``sigma`` = 0 the count is ⌊(gap − edge) / Nc⌋: a key posture recurs exactly every Nc frames.
    With ``sigma`` > 0 it is the expected count under the programme's own gap model (the c-th key posture
    after the end detection falls at c Nc ± sigma √c frames): Σ_c Φ((gap − edge − c Nc) / (sigma √c)).
    The hard count is brittle when Nc is a frame or two off the walker's period: 84 frames after the last
    detection at a period of 28 hold three key postures, but ⌊84 / 28.3⌋ = 2, so a path was not charged
    for leaving out a true detection near the end (synthetic detection sets, seeds 62, 68). (Counting a
    cycle as soon as Nc − Δt/2 frames fit made the mirror chain win on three of the seven walking scenes:
    a chain that starts late is then charged for a key posture the video may never have shown.)
    """
    g = np.maximum(np.asarray(gap, float) - edge, 0.0)
    if sigma <= 0:
        return np.floor(g / Nc)
    from scipy.special import ndtr
    c = np.arange(1, max_cycles + 1, dtype=float)
    return ndtr((g[..., None] - c * Nc) / (sigma * np.sqrt(c))).sum(-1)


def transition_logp(xy_a, h_a, o_a, xy_b, h_b, o_b, c, p: ViterbiParams, dc: float,
                    dframe=None, Nc: float = 30.0, gap_sigma_frames: float = np.inf) -> np.ndarray:
    """log T from states a (P, ...) to states b (..., C) spanning c cycles (broadcast arrays).

    Parameters
    ----------
    xy_a, xy_b : ndarray (..., 2)
        Ground positions, metres (grid cell centres).
    h_a, h_b : ndarray
        Continuous headings, radians (for the direction of the displacement).
    o_a, o_b : ndarray, int
        Heading bins.
    c : ndarray
        Cycles spanned (NaN: not allowed).
    dframe : ndarray, optional
        Frame gaps; with ``Nc`` and ``gap_sigma_frames`` (``gap_sigma`` at the video's fps, frames;
        inf: off) they add −½((Δf − c Nc)/(σ √c))².
    """
    d = xy_b - xy_a
    dist = np.hypot(d[..., 0], d[..., 1])
    cc = np.where(np.isnan(c), 1.0, c)
    radial = (dist - cc * dc) / (np.maximum(cc, 1.0) * p.ring_sigma)
    mean_h = np.arctan2(np.sin(h_a) + np.sin(h_b), np.cos(h_a) + np.cos(h_b))
    ang = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - mean_h)
    nb = p.heading_bins
    do = np.abs(wrap_angle((o_b - o_a) * 2 * np.pi / nb)) / (2 * np.pi / nb)
    do = np.rint(do)
    max_do = np.where(cc <= 1.5, 1, 2)
    log_nb = np.log((1 - p.p_same_heading) / 2)
    lp_o = np.where(do == 0, np.log(p.p_same_heading), do * log_nb)
    lp = (-0.5 * radial**2 - 0.5 * (ang / p.angle_sigma) ** 2 + lp_o
          - np.maximum(np.ceil(cc - 1e-6) - 1, 0) * p.miss_penalty)
    if dframe is not None and np.isfinite(gap_sigma_frames):
        lp = lp - 0.5 * ((dframe - cc * Nc) / (gap_sigma_frames * np.sqrt(np.maximum(cc, 1.0)))) ** 2
    return np.where(np.isnan(c) | (do > max_do), -np.inf, lp)


def link_viterbi(hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, fps: float,
                 params: ViterbiParams | None = None, *, n_frames: int = 0, b_ref: float = 0.0) -> Track:
    """Best path through the detection hypotheses.

    Parameters
    ----------
    hyp : dict
        Hypotheses artefact (``frame``, ``score``, optional ``key``, ``alpha``), length N.
    ground_xy : ndarray of shape (N, 2)
        Ground positions, metres.
    heading : ndarray of shape (N,)
        World headings from the detector, radians.
    fps : float
        Frames per second of the video.
    params : ViterbiParams, optional
    n_frames : int, optional
        Frames of the video (0: the hypotheses' ``n_frames``, else the last hypothesis' frame + 1); sets
        the key postures a path is charged for missing after its last detection.
    b_ref : float, optional
        The emission's reference score (0: from ``params.score_reference``). :func:`rival_chain` passes
        the retained path's, so that both objectives are on the same scale.

    Returns
    -------
    Track
        ``success`` is False when fewer than two detections could be linked. ``frame`` and
        ``ground_xy`` are the centroids of the retained responses (``timing_window``); ``hypothesis``
        indexes the hypothesis the programme chose. ``params``, ``n_frames`` and ``b_ref`` of the track
        are the constants of the pass that produced it.

    Notes
    -----
    With ``cycle_from_path`` (default) the programme runs a second time with Nc and dc measured on the
    first pass's path when they differ from the given ones by ``cycle_refit_min`` frames or more.
    """
    p = params or ViterbiParams()
    tr = _link_once(hyp, ground_xy, heading, fps, p, n_frames, b_ref)
    if not p.cycle_from_path or len(tr.frame) < 3:
        return tr
    Nc = p.cycle_frames * fps / p.reference_fps
    Dt = p.cycle_tolerance * fps / p.reference_fps
    key_all = np.asarray(hyp.get("key", np.zeros(len(np.asarray(hyp["frame"])), int)), int)
    key, phases = key_all[tr.hypothesis], _key_phases(key_all, p)
    c = _cycles_between(np.diff(tr.frame).astype(float), phases[key[:-1]], phases[key[1:]], Nc, Dt,
                        p.max_cycles)
    if not np.all(np.isfinite(c)) or c.sum() < 2:
        return tr
    nc_hat = float(np.diff(tr.frame).sum() / c.sum())            # frames per cycle at fps
    dc_hat = float(np.hypot(*np.diff(tr.ground_xy, axis=0).T).sum() / c.sum())   # metres per cycle
    if abs(nc_hat - Nc) < p.cycle_refit_min * fps / p.reference_fps:
        return tr
    cycle = nc_hat * p.reference_fps / fps
    p2 = replace(p, cycle_frames=cycle, speed=dc_hat * p.reference_fps / cycle, cycle_from_path=False)
    tr2 = _link_once(hyp, ground_xy, heading, fps, p2, n_frames, b_ref)
    tr2.message += f" (second pass: Nc {cycle:.1f} frames at {p.reference_fps:g} fps from the first pass)"
    return tr2


def _check_params(p: ViterbiParams, fps: float) -> None:
    """Misuse of the constants raises (the engine checks a stage's values before it runs)."""
    if len(p.heading_offsets_deg) != len(p.heading_offset_logp):
        raise ValueError("link_viterbi: heading_offsets and heading_offset_logp must have the same length")
    if fps <= 0:
        raise ValueError(f"link_viterbi: fps must be > 0, got {fps}")
    if p.reward_per not in ("cycle", "detection"):
        raise ValueError(f"link_viterbi: reward_per must be 'cycle' or 'detection', got {p.reward_per!r}")
    if p.score_reference not in ("quantile", "median"):
        raise ValueError("link_viterbi: score_reference must be 'quantile' or 'median', "
                         f"got {p.score_reference!r}")
    if p.edge_count not in ("floor", "soft"):
        raise ValueError(f"link_viterbi: edge_count must be 'floor' or 'soft', got {p.edge_count!r}")
    if not 0.0 <= p.score_quantile <= 1.0:
        raise ValueError(f"link_viterbi: score_quantile must be in [0, 1], got {p.score_quantile}")


@dataclass
class _Scale:
    """The programme's constants at the video's fps (frames, metres)."""

    Nc: float           # frames per cycle
    Dt: float           # window half-width, frames
    dc: float           # metres per cycle
    Gs: float           # gap sigma, frames (inf: flat window)

    @classmethod
    def of(cls, p: ViterbiParams, fps: float) -> "_Scale":
        return cls(Nc=p.cycle_frames * fps / p.reference_fps, Dt=p.cycle_tolerance * fps / p.reference_fps,
                   dc=p.speed * p.cycle_frames / p.reference_fps,
                   Gs=p.gap_sigma * fps / p.reference_fps if p.gap_sigma > 0 else np.inf)


def _candidates(frame: np.ndarray, score: np.ndarray, ground_xy: np.ndarray, heading: np.ndarray,
                n_frames: int, p: ViterbiParams) -> tuple[np.ndarray, int]:
    """Indices of the usable hypotheses (finite, positive score, inside the edges, the strongest
    ``max_per_frame`` of each frame) and the number of frames of the video."""
    n_frames = int(n_frames)
    if n_frames <= 0:   # unknown: nothing is known to lie beyond the last hypothesis
        n_frames = int(frame.max()) + 1 + max(int(p.edge_frames), 0)
    # a spatio-temporal template at the first or last frame sees a repeated frame in place of t-1 or t+1:
    # its score is not evidence (default walking scene: 0.87 at frame 0, the best of the sequence)
    inside = (frame >= p.edge_frames) & (frame <= n_frames - 1 - p.edge_frames)
    cand = np.flatnonzero(np.all(np.isfinite(ground_xy), 1) & np.isfinite(heading) & (score > 0) & inside)
    if p.max_per_frame > 0 and len(cand):
        order = cand[np.lexsort((-score[cand], frame[cand]))]
        fo = frame[order]
        rank = np.arange(len(order)) - np.searchsorted(fo, fo, side="left")
        cand = np.sort(order[rank < p.max_per_frame])
    return cand, n_frames


def _reference_score(frame: np.ndarray, score: np.ndarray, cand: np.ndarray, p: ViterbiParams,
                     b_ref: float) -> float:
    """b_ref of the emission: given, or from ``score_reference`` over the candidates."""
    if b_ref > 0:
        return float(b_ref)
    if not len(cand):
        return 1.0
    if p.score_reference == "median":
        return float(np.median(score[cand]))
    fu, inv = np.unique(frame[cand], return_inverse=True)
    best_f = np.zeros(len(fu))
    np.maximum.at(best_f, inv, score[cand])
    return float(np.quantile(best_f, p.score_quantile))


@dataclass
class _States:
    """The programme's states (candidate × heading offset), sorted by frame."""

    hyp: np.ndarray     # hypothesis index
    h: np.ndarray       # continuous heading, radians
    o: np.ndarray       # heading bin
    xy: np.ndarray      # grid cell centre, metres
    f: np.ndarray       # frame
    ph: np.ndarray      # phase of the key posture
    e: np.ndarray       # emission (log units)

    @classmethod
    def build(cls, cand, frame, score, key, ground_xy, heading, phases, b_ref, p: ViterbiParams) -> "_States":
        n_off = len(p.heading_offsets_deg)
        hi = np.repeat(cand, n_off)
        off = np.tile(np.arange(n_off), len(cand))
        s_h = wrap_angle(heading[hi] + np.asarray(p.heading_offsets, float)[off])
        s_o = np.mod(np.rint(s_h / (2 * np.pi / p.heading_bins)), p.heading_bins).astype(int)
        s_xy = np.rint(ground_xy[hi] / p.grid_cell) * p.grid_cell
        s_e = (p.score_weight * np.log(score[hi] / b_ref) + np.asarray(p.heading_offset_logp, float)[off]
               + (0.0 if p.reward_per == "cycle" else p.reward))
        order = np.argsort(frame[hi], kind="stable")
        return cls(*(a[order] for a in (hi, s_h, s_o, s_xy, frame[hi], phases[key[hi]], s_e)))


def _forward(st: _States, s_start: np.ndarray, sc: _Scale, n_keys: int, n_phases: int, p: ViterbiParams
             ) -> tuple[np.ndarray, np.ndarray]:
    """Best score of a path ending in each state, and its predecessor (−1: the path starts there)."""
    S = len(st.f)
    delta = np.full(S, -np.inf)
    back = np.full(S, -1)
    max_gap = p.max_cycles * sc.Nc + sc.Dt * np.sqrt(p.max_cycles)
    # shortest gap a transition can span: one cycle for a single key posture, else the smallest phase step
    min_gap = sc.Nc - sc.Dt if n_keys == 1 and n_phases <= 1 else max(sc.Nc * 0.1, 1.0)
    frames_u, starts = np.unique(st.f, return_index=True)
    ends = np.append(starts[1:], S)
    for f, a, b in zip(frames_u, starts, ends):
        lo = np.searchsorted(st.f, f - max_gap, side="left")
        hi_p = np.searchsorted(st.f, f - max(min_gap, 1.0), side="right")  # strictly earlier, minimal gap
        cur = slice(a, b)
        best = st.e[cur] + s_start[cur]  # a path may start here
        arg = np.full(b - a, -1)
        if hi_p > lo:
            prv = slice(lo, hi_p)
            c = _cycles_between((f - st.f[prv])[:, None], st.ph[prv][:, None], st.ph[cur][None, :], sc.Nc,
                                sc.Dt, p.max_cycles)
            lt = transition_logp(st.xy[prv][:, None, :], st.h[prv][:, None], st.o[prv][:, None],
                                 st.xy[cur][None, :, :], st.h[cur][None, :], st.o[cur][None, :], c, p, sc.dc,
                                 dframe=(f - st.f[prv])[:, None], Nc=sc.Nc, gap_sigma_frames=sc.Gs)
            tot = delta[prv][:, None] + lt
            j = np.argmax(tot, axis=0)
            v = tot[j, np.arange(b - a)]
            better = v + st.e[cur] > best
            best = np.where(better, v + st.e[cur], best)
            arg = np.where(better, lo + j, -1)
        delta[cur] = best
        back[cur] = arg
    return delta, back


def _link_once(hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, fps: float, p: ViterbiParams,
               n_frames: int = 0, b_ref: float = 0.0) -> Track:
    """One run of the programme with the constants ``p`` (see :func:`link_viterbi`)."""
    _check_params(p, fps)
    frame = np.asarray(hyp["frame"], int)
    N = len(frame)
    score = np.asarray(hyp["score"], float)
    key = np.asarray(hyp.get("key", np.zeros(N, int)), int)
    n_keys = int(key.max()) + 1 if N else 1
    phases = _key_phases(key, p)
    if len(phases) < n_keys:
        raise ValueError(f"link_viterbi: key_phases has {len(phases)} entries but hypotheses use {n_keys} keys")
    if N == 0:
        return Track.from_selection(np.zeros(0, int), np.zeros(0), hyp, np.zeros((0, 2)), 0.0,
                                    "no hypotheses")
    sc = _Scale.of(p, fps)
    n_frames = n_frames if n_frames > 0 else int(np.asarray(hyp.get("n_frames", 0)).reshape(-1)[0])
    cand, n_frames = _candidates(frame, score, ground_xy, heading, n_frames, p)
    b_ref = _reference_score(frame, score, cand, p, b_ref)
    st = _States.build(cand, frame, score, key, ground_xy, heading, phases, b_ref, p)
    per_cycle = p.reward_per == "cycle"
    # per cycle: the whole cycles before a path's first detection are key postures it missed
    Es = sc.Gs if (p.edge_count == "soft" and np.isfinite(sc.Gs)) else 0.0
    s_start = -p.miss_penalty * _edge_misses(st.f, sc.Nc, p.edge_frames, Es) if per_cycle else np.zeros(len(st.f))
    if len(st.f) == 0:
        return Track.from_selection(np.zeros(0, int), np.zeros(0), hyp, ground_xy, 0.0,
                                    f"viterbi: none of {N} hypotheses is usable (finite, positive score, "
                                    f"{p.edge_frames} or more frames from either end)")
    delta, back = _forward(st, s_start, sc, n_keys, len(phases), p)
    s_end = -p.miss_penalty * _edge_misses(n_frames - 1 - st.f, sc.Nc, p.edge_frames, Es) if per_cycle else 0.0
    total = delta + s_end
    end = int(np.argmax(total))
    path = []
    k = end
    while k >= 0:
        path.append(k)
        k = back[k]
    path = np.array(path[::-1], int)
    msg = f"viterbi: {len(path)} of {N} hypotheses retained (score {total[end]:.1f})"
    sel = st.hyp[path]
    _, r_frame, r_xy = refine_key_times(frame[sel], ground_xy[sel], heading[sel], key[sel], frame[cand],
                                        ground_xy[cand], heading[cand], key[cand], score[cand], b_ref,
                                        p.timing_window * fps / p.reference_fps)
    if len(r_frame) > 1 and np.any(np.diff(r_frame) <= 0):   # closer keys than the window: keep the frames
        r_frame, r_xy = frame[sel], ground_xy[sel]
    head = blend_motion_headings(r_xy, st.h[path], p.motion_heading_weight)
    tr = Track.from_selection(sel, head, hyp, ground_xy, float(total[end]), msg)
    tr.frame, tr.ground_xy = r_frame.astype(int), r_xy   # path order = frame order (sel sorted by frame)
    # what this path's objective used (rival_chain scores on the same scale)
    tr.params, tr.n_frames, tr.b_ref = replace(p, cycle_from_path=False), n_frames, b_ref
    return tr


def blend_motion_headings(xy: np.ndarray, heading: np.ndarray, weight: float, min_chord: float = 0.3
                          ) -> np.ndarray:
    """Headings (K,) of a path's detections moved ``weight`` of the way towards the direction of travel.

    Parameters
    ----------
    xy : ndarray of shape (K, 2)
        Ground positions of the path's detections in temporal order, metres.
    heading : ndarray of shape (K,)
        Their headings, radians.
    weight : float
        0 keeps ``heading``; 1 takes the direction of the chord from the previous to the next detection
        (one-sided at the ends).
    min_chord : float
        Chords shorter than this (metres; standing, or a golf swing) leave the heading alone, as do
        chords more than 90° from it (a heading the detector got backwards is the DP's business).
    """
    xy, heading = np.asarray(xy, float), np.asarray(heading, float)
    K = len(heading)
    if K < 2 or weight == 0:
        return heading.copy()
    i = np.arange(K)
    d = xy[np.minimum(i + 1, K - 1)] - xy[np.maximum(i - 1, 0)]
    move = np.arctan2(d[:, 1], d[:, 0])
    dev = wrap_angle(move - heading)
    ok = (np.hypot(d[:, 0], d[:, 1]) >= min_chord) & (np.abs(dev) < np.pi / 2)
    return wrap_angle(heading + np.where(ok, weight * dev, 0.0))


def rival_chain(hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, fps: float, track: Track,
                params: ViterbiParams | None = None, keep_away: float = 0.25) -> Track:
    """The best path that keeps ``keep_away`` cycles away from every detection of ``track``.

    For a walker seen from the side the left-leg-forward key posture and its mirror (right leg forward)
    have the same silhouette, so a second chain half a cycle off is always there; how close its
    objective comes to the retained one's says how sure the linker is of the legs.

    Parameters
    ----------
    hyp, ground_xy, heading, fps, params
        As for :func:`link_viterbi`.
    track : Track
        The retained path.
    keep_away : float
        Hypotheses closer than this many cycles (Nc) to a retained frame are left out.

    Returns
    -------
    Track
        The rival path (``success`` False when none of two or more detections exists).
    """
    p = params or ViterbiParams()
    # score the rival with the retained path's constants (its pass's Nc and dc, its b_ref): masking the
    # retained detections changes the per-frame best scores, and a second pass would re-estimate Nc
    p = getattr(track, "params", None) or p
    n_frames, b_ref = int(getattr(track, "n_frames", 0)), float(getattr(track, "b_ref", 0.0))
    frame = np.asarray(hyp["frame"], int)
    if len(track.frame) == 0 or len(frame) == 0:
        return Track.from_selection(np.zeros(0, int), np.zeros(0), hyp, ground_xy, -np.inf, "no rival")
    Nc = p.cycle_frames * fps / p.reference_fps
    near = np.min(np.abs(frame[:, None] - np.asarray(track.frame)[None, :]), axis=1) < keep_away * Nc
    masked = dict(hyp, score=np.where(near, 0.0, np.asarray(hyp["score"], float)))
    return link_viterbi(masked, ground_xy, heading, fps, p, n_frames=n_frames, b_ref=b_ref)
