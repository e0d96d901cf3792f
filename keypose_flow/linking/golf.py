"""Golf: the best ordered address -> (top) -> finish of each swing.

A swing is a chain of hypotheses of the keys in ``order`` (e.g. address, top, finish) with increasing
frames, gaps within [min, max] seconds, the same place on the ground (within ``max_distance``) and the same
heading (within ``max_heading_change``). The middle keys are optional at a penalty. The chain maximising
Σ [reward + w log(b / b_med)] is found by a small dynamic programme over the ordered keys (vectorised over
hypothesis pairs); further swings are extracted from the frames the earlier ones do not cover.

Timing. Given the keys' phases in the motion model (``key_phases``: address 0, top ≈ 0.45, finish 1), the gap
between keys i and j should be ``(φ_j − φ_i) · D`` for the swing's duration D. D is unknown (golfers and
slow-motion clips differ several-fold), so the DP is run for every D of a geometric grid and the best swing
over D is kept; each gap pays ``(log(gap / ((φ_j − φ_i) D)))² / (2 σ²)`` (σ = ``timing_sigma``). This only
constrains the *relative* timing of three keys: an address → top → finish whose top lands in the address hold
is penalised, an address → finish pair is free.

Held keys. The address (first key) is a held pose: the frames of the hold look alike, and its key frame is
the hold's *end* (the last frame before the takeaway); the finish (last key) is held too, from its key frame
on. Before linking, an address hypothesis is dropped when a later one at the same place within ``hold_gap``
seconds scores at least ``hold_ratio`` × the best of the hold so far, and it hands that best score on; the
finish symmetrically keeps the hold's first frame. So every hold is one candidate, at its end (address) or
start (finish), with the hold's best score.

Still holds. On real video the scores alone do not show a hold (the GolfDB clip: address templates 0.50–0.53
in the hold, 0.54–0.56 at the impact, and the score-based hold ran on into the takeaway). With a static camera
the linker stage passes the golfer's frame-difference motion (:mod:`keypose_flow.linking.stillness`): each
address / finish inside a still run collapses to one candidate at the run's last / first frame with a bonus
``hold_weight · log(1 + duration / hold_scale)``, and every address / finish pays ``hold_weight`` × the
normalised motion just before / after it. On the synthetic eval swings this moved the address 1 frame
closer to the truth (14, 30, 37 vs 13, 30, 37), on the real clip from the impact (148) to the hold's end (64).
The motion is first median-filtered over ``motion_smooth`` frames: the real clip repeats every third frame,
and single-frame flickers of the waggle cut its address hold at 58 instead of 70 (2026-12-18); a median
keeps the steps where a hold begins or ends.

Where the golfer is (``mover_radius``, static camera, the linker stage): hypotheses farther than that on
the ground from the bottom of what moves in the clip
(:func:`keypose_flow.detect.bank_camera.person_foot_pixel`) are left out — stress scene g02 linked a
stronger "swing" of clutter 2.4 m away. The top (``top_from_image``): :func:`time_top` after linking;
the finish (``finish_from_image``): :func:`time_finish`, the hands' stop after the impact instead of the
whole body's still hold (which starts when the hips and the trailing foot have settled, later).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from keypose_flow.linking.common import Track, wrap_angle
from keypose_flow.linking.stillness import moving_before_after, still_runs
from keypose_flow.params import param

__all__ = ["GolfParams", "link_golf", "time_top", "time_finish", "stance_heading"]


@dataclass
class GolfParams:
    """Attributes
    ----------
    order : list of str
        Key names of a swing in temporal order; the first and last are required.
    min_gap, max_gap : float
        Allowed time between consecutive keys of a swing, seconds.
    max_distance : float
        Ground distance allowed between the keys of a swing, metres.
    max_heading_change_deg : float
        Heading change allowed between keys, degrees (``max_heading_change``: radians).
    skip_penalty : float
        Log penalty for a missing middle key.
    reward, score_weight : float
        Per-key log reward and weight of log(b / median b).
    max_swings : int
    min_swing_score : float
        A further swing is kept only if its objective exceeds this.
    key_phases : list of float or None
        Phase of each key of ``order`` in the motion model (increasing); None: no timing term.
    timing_sigma : float
        σ of log(gap / expected gap) (see the module docstring); <= 0: no timing term.
    tempo_min, tempo_max : float
        Swing durations D searched, seconds per unit of phase.
    tempo_step : float
        Ratio of consecutive D of the grid.
    hold_ratio : float
        A later (address) or earlier (finish) hypothesis at the same place takes over a held key when it
        scores at least this fraction of the hold's best; <= 0 or > 1 keeps every hypothesis.
    hold_gap : float
        Longest time between consecutive hypotheses of one hold, seconds.
    hold_weight, hold_scale : float
        With the person's frame-difference ``motion`` given, a held key (address, finish) inside a still
        run of the video gains ``hold_weight · log(1 + duration / hold_scale)`` for the run's duration
        (seconds) and moves to the run's last (address) or first (finish) frame; every held key pays
        ``hold_weight`` × the normalised motion (0–1) in the ``min_hold`` seconds before (address) or
        after (finish) it (0: off).
    still_fraction, min_hold : float
        Still runs (:func:`keypose_flow.linking.stillness.still_runs`): the threshold between the 5th
        and 90th percentiles of the motion, and the shortest run, seconds.
    hold_radius : float
        Hypotheses of one hold lie within this fraction of their template height of each other across
        the image and twice that up and down (the anchor's height moves with the template's scale), from
        ``u``, ``v``, ``height_px``; without them: within ``max_distance`` on the ground.
    finish_from_image : bool
        Static camera: the finish moves to the hands' stop after the impact (:func:`time_finish`).
    address_feet : {"off", "key", "swing"}
        Static camera, templates connected: the address key's ground anchor row re-measured from its
        template's feet on the clip's median image (:func:`keypose_flow.placement.golf.feet_row`); "swing":
        the swing's keys all take that ground point, "key": the address key alone.
    feet_band, feet_search : float, int
        :func:`keypose_flow.placement.golf.feet_row`'s ``band`` and ``search``.
    finish_window : float
        Seconds: farther from the linked finish than this, the image's finish is not taken.
    """

    order: list[str] = param(factory=lambda: ["address", "top", "finish"],
                             doc="key names of a swing in order; first and last required")
    min_gap: float = param(0.2, "shortest time between consecutive keys, s", low=0)
    max_gap: float = param(4.0, "longest time between consecutive keys, s", low=0, low_open=True)
    max_distance: float = param(0.5, "ground distance allowed between a swing's keys, m", low=0)
    max_heading_change_deg: float = param(50.0, "change of the model frame heading allowed between keys "
                                                "(the hips turn ~140° from top to finish; the frame does not), "
                                                "degrees", low=0)
    skip_penalty: float = param(1.0, "log penalty for a missing middle key")
    reward: float = param(1.0, "log reward per key")
    score_weight: float = param(5.0, "weight of log(b / median b): a chain of strong detections beats a "
                                     "longer chain of clutter")
    max_swings: int = param(1, "swings to extract", low=1)
    min_swing_score: float = param(0.0, "objective a further swing must exceed")
    key_phases: list[float] | None = param(None, "phase of each key of 'order' in the motion model, increasing "
                                                 "(null: from the motion_model input; none: no timing term)")
    timing_sigma: float = param(0.3, "σ of log(gap / expected gap) for the keys' phases at the best swing "
                                     "duration (0: off)", low=0)
    tempo_min: float = param(0.5, "shortest swing duration searched, seconds per unit of phase", low=0,
                             low_open=True)
    tempo_max: float = param(16.0, "longest swing duration searched (slow-motion clips), s", low=0, low_open=True)
    tempo_step: float = param(1.04, "ratio of consecutive swing durations of the search grid", low=1,
                              low_open=True)
    hold_ratio: float = param(0.85, "a held key (address: its last frame, finish: its first) moves to the "
                                    "next hypothesis at the same place scoring this fraction of the hold's "
                                    "best (0: off)", low=0)
    hold_gap: float = param(0.3, "longest time between two hypotheses of one hold, s", low=0)
    hold_radius: float = param(0.08, "hypotheses of one hold lie within this fraction of their template height "
                                     "of each other (twice that up and down)", low=0)
    hold_weight: float = param(1.0, "static camera: an address / finish inside a still run of the golfer's box "
                                    "gains hold_weight · log(1 + seconds / hold_scale) and takes the run's "
                                    "last / first frame (0: scores alone)", low=0)
    hold_scale: float = param(0.5, "seconds of still hold worth log 2 of evidence", low=0, low_open=True)
    still_fraction: float = param(0.25, "a frame is still below m5 + still_fraction · (m90 − m5) of the "
                                        "video's motion percentiles", low=0, high=1)
    min_hold: float = param(0.25, "shortest still run, s", low=0)
    motion_smooth: int = param(3, "frames of the running median over the golfer's motion before the still runs "
                                  "(real clips repeat every third frame: 30 fps from 24; a waggle flickers); "
                                  "1: none", low=1)
    top_from_image: bool = param(True, "static camera: the swing's top is timed by the image — where the "
                                       "golfer's hands and club stop (upper-body motion minimum between "
                                       "address and impact) and the club shaft turns back "
                                       "(keypose_flow.detect.shaft) — instead of the chosen top hypothesis "
                                       "or the timing prior (false: the detections and timing alone)")
    mover_radius: float = param(0.75, "static camera: hypotheses farther than this on the ground from where the "
                                      "golfer stands (the bottom of what moves in the clip) are left out, "
                                      "metres (0: off; kept all when none of the first or last key is near)",
                                low=0)
    top_window: float = param(0.2, "a top hypothesis within this many seconds of the image's top lends that "
                                   "key its place, heading and α (else the address's)", low=0)
    finish_from_image: bool = param(True, "static camera: the swing's finish is timed by the image — the "
                                          "first frame of the hands' stop 0.25-1.5 s after the impact "
                                          "(keypose_flow.detect.shaft.finish_from_motion), as the mocap's "
                                          "finish is the hands' slowest frame there — instead of the start of "
                                          "the whole body's still hold (false: the linked finish)")
    finish_window: float = param(1.0, "the image's finish replaces the linked one only within this many "
                                      "seconds of it", low=0)
    view_interpolation: bool = param(True, "with the templates input: each retained key's view between the "
                                           "bank's views, from the chamfer costs of the neighbouring views "
                                           "(keypose_flow.detect.golf_view); false: the template's view")
    view_resize: float = param(1.0, "view_interpolation: the detector's resize (its frames are the scene's "
                                    "times this)", low=0, low_open=True)
    one_stance: bool = param(True, "the keys of a swing share one frame heading, the circular mean of "
                                   "theirs (the feet stay planted from address to finish; each key's view "
                                   "is 45° quantised); false: each key keeps its own")
    address_feet: str = param("off", "static camera, with the templates input: the address key's ground "
                                       "anchor row from its template's feet on the clip's median image "
                                       "(keypose_flow.placement.golf.feet_row); 'swing': every key of the "
                                       "swing stands there, 'key': the address key alone moves (the swing "
                                       "stands at the keys' mean), 'off' (default: on the 12 stress train "
                                       "swings 'key' with the stature prior was no gain over the prior "
                                       "alone, docs/notes/2026-12-18f-golf.md)",
                              choices=("off", "key", "swing"))
    feet_band: float = param(0.12, "address_feet: the template's points within this fraction of its height "
                                   "above its lowest point are its feet", low=0, low_open=True, high=1)
    feet_search: int = param(8, "address_feet: vertical offsets searched, ± pixels (an optimum on the edge "
                                "moves nothing)", low=1)

    @property
    def max_heading_change(self) -> float:
        """``max_heading_change_deg`` in radians."""
        return float(np.deg2rad(self.max_heading_change_deg))


def _best_chain(cands: list[np.ndarray], frame, xy, heading, e, fps, p: GolfParams):
    """Best chain over the tempo grid (timing term) or the plain DP; (score, hypothesis indices)."""
    phases = None if p.key_phases is None else np.asarray(p.key_phases, float)
    if phases is None or p.timing_sigma <= 0:
        return _best_chain_at(cands, frame, xy, heading, e, fps, p, None)
    if len(phases) != len(cands) or np.any(np.diff(phases) <= 0):
        raise ValueError(f"link_golf: key_phases {phases.tolist()} must give one increasing phase per key "
                         f"of 'order' ({len(cands)} keys); take them from the motion model's key_phases")
    lo, hi = p.tempo_min, p.tempo_max
    n = int(np.floor(np.log(hi / lo) / np.log(p.tempo_step))) + 1
    best, chain = -np.inf, []
    for D in lo * p.tempo_step ** np.arange(n):
        b, c = _best_chain_at(cands, frame, xy, heading, e, fps, p, phases * D * fps)
        if b > best:
            best, chain = b, c
    return best, chain


def _best_chain_at(cands: list[np.ndarray], frame, xy, heading, e, fps, p: GolfParams, expected):
    """DP over the ordered keys; ``expected (K,)``: frames of the keys after the first for one tempo
    (None: no timing term). Returns (score, list of hypothesis indices) or (-inf, [])."""
    K = len(cands)
    delta = [np.full(len(c), -np.inf) for c in cands]
    back = [np.full((len(c), 2), -1) for c in cands]  # (key level, index within level)
    delta[0] = e[cands[0]].copy()
    for k in range(1, K):
        cur = cands[k]
        if len(cur) == 0:
            continue
        for j in range(k - 1, -1, -1):          # predecessor level (skipping middle keys)
            prv = cands[j]
            if len(prv) == 0 or not np.isfinite(delta[j]).any():
                continue
            skipped = k - j - 1
            gap = (frame[cur][None, :] - frame[prv][:, None]) / fps
            ok = (gap >= p.min_gap * (skipped + 1)) & (gap <= p.max_gap * (skipped + 1))
            dist = np.linalg.norm(xy[cur][None, :, :] - xy[prv][:, None, :], axis=-1)
            dh = np.abs(wrap_angle(heading[cur][None, :] - heading[prv][:, None]))
            ok &= (dist <= p.max_distance) & (dh <= p.max_heading_change)
            tot = np.where(ok, delta[j][:, None] - skipped * p.skip_penalty, -np.inf)
            if expected is not None:
                r = np.log(np.maximum(gap, 1e-9) * fps / (expected[k] - expected[j]))
                tot = tot - 0.5 * (r / p.timing_sigma) ** 2
            i = np.argmax(tot, axis=0)
            v = tot[i, np.arange(len(cur))] + e[cur]
            better = v > delta[k]
            delta[k] = np.where(better, v, delta[k])
            back[k][better] = np.stack([np.full(better.sum(), j), i[better]], 1)
    if len(cands[-1]) == 0 or not np.isfinite(delta[-1]).any():
        return -np.inf, []
    i = int(np.argmax(delta[-1]))
    best = float(delta[-1][i])
    chain, k = [], K - 1
    while k >= 0 and i >= 0:
        chain.append(int(cands[k][i]))
        k, i = back[k][i]
    return best, chain[::-1]


def _merge_holds(frame, xy, heading, key, score, available, k, fps, p: GolfParams, forward: bool, img=None):
    """Collapse the holds of key ``k`` (module docstring).

    Hypotheses of key ``k`` are visited in time order (backwards for ``forward=False``); a hypothesis is
    taken over by the next one within ``hold_gap`` that lies near the hold's best hypothesis so far (not
    near the previous one, so a hold cannot drift), faces the same way (heading within half of
    ``max_heading_change``) and scores at least ``hold_ratio`` × that best.

    Returns
    -------
    available : ndarray of shape (N,) bool
        Without the taken-over hypotheses.
    score : ndarray of shape (N,)
        The hold's best score at the hypothesis that ends (``forward``) or starts it.
    xy : ndarray of shape (N, 2)
        The median ground position of the hold's strong members (score >= ``hold_ratio`` × the hold's
        best) there: the golfer stands still.
    """
    xy = np.asarray(xy, float).copy()
    score = np.asarray(score, float).copy()
    if not (0 < p.hold_ratio <= 1) or p.hold_gap <= 0:
        return available, score, xy
    idx = np.flatnonzero(available & (key == k))
    if len(idx) < 2:
        return available, score, xy
    idx = idx[np.argsort(frame[idx] if forward else -frame[idx], kind="stable")]
    available = available.copy()
    gap = p.hold_gap * fps
    raw = score.copy()
    best = {int(i): int(i) for i in idx}          # hypothesis -> the best member of its hold
    members = {int(i): [int(i)] for i in idx}
    for a in range(len(idx)):                     # O(n²) over one key's hypotheses (n ~ 100s)
        i = int(idx[a])
        if not available[i]:
            continue
        r = best[i]
        later = idx[a + 1:]
        dt = np.abs(frame[later] - frame[i])
        if img is None:
            close = np.linalg.norm(xy[later] - xy[r], axis=1) <= p.max_distance
        else:
            u, v, h = img
            tol = p.hold_radius * np.minimum(h[later], h[r])
            close = (np.abs(u[later] - u[r]) <= tol) & (np.abs(v[later] - v[r]) <= 2 * tol)
        same_way = np.abs(wrap_angle(heading[later] - heading[r])) <= 0.5 * p.max_heading_change
        near = (dt > 0) & (dt <= gap) & close & same_way & (raw[later] >= p.hold_ratio * raw[r])
        if near.any():
            c = int(later[np.flatnonzero(near)[0]])   # the next strong one of the hold takes over
            if raw[r] > raw[best[c]]:
                best[c] = r
            members[c] = members[c] + members[i]
            available[i] = False
    for i in idx[available[idx]]:
        m = np.asarray(members[int(i)])
        if len(m) > 1:
            b = raw[best[int(i)]]
            score[i] = b
            strong = m[raw[m] >= p.hold_ratio * b]
            xy[i] = np.median(xy[strong], axis=0)
    return available, score, xy


def _still_holds(frame, xy, heading, key, score, available, keys_fw, motion, fps, p: GolfParams):
    """Collapse each held key inside a still run of ``motion`` into one hypothesis (module docstring).

    Returns (available, score, xy, frame, bonus, rep): the run's representative has the run's best score
    of that key and facing, the median position of its strong members, the run's last (address) or first
    (finish) frame and the hold bonus; ``rep`` marks the representatives.
    """
    available, score, xy = available.copy(), score.copy(), xy.copy()
    frame = frame.copy()
    bonus, rep = np.zeros(len(score)), np.zeros(len(score), bool)
    for a, b in still_runs(motion, fps, p.still_fraction, p.min_hold):
        dur = (b - a + 1) / fps
        for k, forward in keys_fw:
            idx = np.flatnonzero(available & (key == k) & (frame >= a) & (frame <= b))
            if not len(idx):
                continue
            best = idx[np.argmax(score[idx])]
            same = idx[np.abs(wrap_angle(heading[idx] - heading[best])) <= 0.5 * p.max_heading_change]
            strong = same[score[same] >= p.hold_ratio * score[best]]
            r = int(strong[np.argmax(frame[strong])] if forward else strong[np.argmin(frame[strong])])
            available[same] = False
            available[r] = True
            score[r] = score[best]
            xy[r] = np.median(xy[strong], axis=0)
            frame[r] = b if forward else a
            bonus[r] = p.hold_weight * np.log1p(dur / p.hold_scale)
            rep[r] = True
    return available, score, xy, frame, bonus, rep


def link_golf(hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, fps: float,
              key_names: list, params: GolfParams | None = None, motion: np.ndarray | None = None) -> Track:
    """Pair the start and end key postures of each swing (arguments as
    :func:`keypose_flow.linking.viterbi.link_viterbi`, plus the detector's ``key_names``).

    ``motion (T,)``, optional: the person's frame-difference motion
    (:func:`keypose_flow.linking.stillness.box_motion`) for the still holds (``hold_weight``)."""
    p = params or GolfParams()
    names = [str(k) for k in key_names]
    missing = [k for k in (p.order[0], p.order[-1]) if k not in names]
    if missing:
        raise ValueError(f"link_golf: key names {names} lack {missing}; set 'order' to the detector's golf "
                         "key names (first and last are required)")
    frame = np.asarray(hyp["frame"], int)
    score = np.asarray(hyp["score"], float)
    key = np.asarray(hyp.get("key", np.zeros(len(frame), int)), int)
    ok = np.all(np.isfinite(ground_xy), 1) & np.isfinite(heading) & (score > 0)
    b_med = np.median(score[ok]) if ok.any() else 1.0
    order = [names.index(k) for k in p.order if k in names]
    if p.key_phases is not None and len(order) != len(p.order):
        raise ValueError(f"link_golf: order {p.order} has keys the detector lacks ({names}); drop them "
                         "from 'order' or from key_phases")
    available = ok.copy()
    img = None
    if all(k in hyp for k in ("u", "v", "height_px")):
        img = tuple(np.asarray(hyp[k], float) for k in ("u", "v", "height_px"))
    xy0 = np.asarray(ground_xy, float)
    hd = np.asarray(heading, float)
    frame_k, bonus, rep = frame, np.zeros(len(frame)), np.zeros(len(frame), bool)
    score_k = score
    if motion is not None and p.hold_weight > 0 and p.hold_scale > 0 and len(frame):
        motion = np.asarray(motion, float)
        if motion.ndim != 1 or len(motion) <= frame.max():
            raise ValueError(f"link_golf: motion must be one value per frame of the video (>= {frame.max() + 1}),"
                             f" got shape {motion.shape}")
        if p.motion_smooth > 1 and len(motion) > p.motion_smooth:
            w = int(p.motion_smooth)
            pad = np.pad(motion, (w // 2, w - 1 - w // 2), mode="edge")
            motion = np.median(np.lib.stride_tricks.sliding_window_view(pad, w), axis=1)
        available, score_k, xy0, frame_k, bonus, rep = _still_holds(
            frame, xy0, hd, key, score, available, [(order[0], True), (order[-1], False)], motion, fps, p)
        # a held key where the golfer moves (the address templates also fit the impact) pays up to
        # hold_weight: the address for the motion just before it, the finish for the motion just after
        before, after = moving_before_after(motion, fps, p.min_hold)
        fk = np.clip(frame_k, 0, len(motion) - 1)
        bonus = bonus - p.hold_weight * np.where(key == order[0], before[fk],
                                                 np.where(key == order[-1], after[fk], 0.0))
    # the score-based holds for everything outside the still runs
    avail_h, held, xy = _merge_holds(frame, xy0, hd, key, score_k, available & ~rep, order[0], fps, p, True,
                                     img)
    avail_h, held, xy = _merge_holds(frame, xy, hd, key, held, avail_h, order[-1], fps, p, False, img)
    available = avail_h | rep
    held = np.where(rep, score_k, held)
    xy = np.where(rep[:, None], xy0, xy)
    frame = frame_k
    e = np.where(ok, p.reward + p.score_weight * np.log(np.maximum(held, 1e-300) / b_med) + bonus, -np.inf)
    chosen, total = [], 0.0
    for s in range(max(p.max_swings, 1)):
        cands = [np.flatnonzero(available & (key == k)) for k in order]
        best, chain = _best_chain(cands, frame, xy, heading, e, fps, p)
        if not chain or (s > 0 and best < p.min_swing_score):
            break
        chosen.extend(chain)
        total += best
        span = (frame >= frame[chain[0]]) & (frame <= frame[chain[-1]])
        available &= ~span
    sel = np.array(sorted(chosen, key=lambda i: frame[i]), int)
    tr = Track.from_selection(sel, heading[sel] if len(sel) else np.zeros(0), hyp, xy, total,
                              f"golf_pair: {len(sel)} key postures retained")
    tr.frame = frame[tr.hypothesis].astype(int)   # a still hold's key frame is the run's end / start
    return tr


def time_top(track: Track, hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, top_frame: int,
             top_key: int, fps: float, params: GolfParams | None = None) -> Track:
    """The track with its swing's top at ``top_frame`` (the image's top, :func:`keypose_flow.detect.shaft.image_top`).

    The swing is the one whose address and finish enclose ``top_frame``. A retained top moves there (its
    hypothesis, place, heading and α kept); without one a top is added: the best-scoring top hypothesis
    within ``top_window`` seconds of it, at the same place and facing (``max_distance``,
    ``max_heading_change``), lends it its place, heading and α, else the swing's first key (the address)
    does. Nothing changes when no swing encloses ``top_frame``.

    Parameters
    ----------
    track : Track
        From :func:`link_golf` (frame-sorted).
    hyp : dict
        The hypotheses (``frame``, ``score``, ``key``, ``alpha``).
    ground_xy, heading : ndarray of shape (N, 2), (N,)
        The hypotheses' ground positions (metres) and frame headings (radians), as given to :func:`link_golf`.
    top_frame : int
    top_key : int
        Index of the top among the detector's key names.
    fps : float
    params : GolfParams, optional

    Returns
    -------
    Track
    """
    p = params or GolfParams()
    fr, key = np.asarray(track.frame, int), np.asarray(track.key, int)
    if len(fr) < 2:
        return track
    before, after = np.flatnonzero(fr < top_frame), np.flatnonzero(fr > top_frame)
    if not len(before) or not len(after) or np.any(fr == top_frame):
        return track                               # outside every swing, or a key is on that frame already
    a, b = int(before[-1]), int(after[0])          # the keys on either side of the image's top
    sel = dict(hypothesis=track.hypothesis.copy(), frame=fr.copy(), ground_xy=track.ground_xy.copy(),
               heading=track.heading.copy(), alpha=track.alpha.copy(), key=key.copy())
    if key[a] == top_key or key[b] == top_key:     # the retained top moves to the image's frame
        sel["frame"][a if key[a] == top_key else b] = int(top_frame)
    else:
        hf, hs = np.asarray(hyp["frame"], int), np.asarray(hyp["score"], float)
        hk = np.asarray(hyp.get("key", np.zeros(len(hf), int)), int)
        ok = (hk == top_key) & (np.abs(hf - top_frame) <= p.top_window * fps) & np.all(np.isfinite(ground_xy), 1)
        ok &= np.linalg.norm(ground_xy - track.ground_xy[a], axis=1) <= p.max_distance
        ok &= np.abs(wrap_angle(heading - track.heading[a])) <= p.max_heading_change
        if ok.any():
            j = int(np.flatnonzero(ok)[np.argmax(hs[ok])])
            alpha = np.asarray(hyp["alpha"], float).reshape(len(hf), -1)[j]
            new = (j, ground_xy[j], float(heading[j]), alpha)
        else:
            new = (int(track.hypothesis[a]), track.ground_xy[a], float(track.heading[a]), track.alpha[a])
        sel["hypothesis"] = np.insert(sel["hypothesis"], b, new[0])
        sel["frame"] = np.insert(sel["frame"], b, int(top_frame))
        sel["ground_xy"] = np.insert(sel["ground_xy"], b, new[1], axis=0)
        sel["heading"] = np.insert(sel["heading"], b, wrap_angle(new[2]))
        sel["alpha"] = np.insert(sel["alpha"], b, new[3], axis=0)
        sel["key"] = np.insert(sel["key"], b, top_key)
    order = np.argsort(sel["frame"], kind="stable")
    sel = {k: v[order] for k, v in sel.items()}
    rejected = track.rejected.copy()
    rejected[sel["hypothesis"]] = False
    return Track(rejected=rejected, score=track.score, success=track.success,
                 message=track.message + f"; top timed by the image at frame {int(top_frame)}", **sel)


def time_finish(track: Track, finish_frame: int, finish_key: int, fps: float,
                params: GolfParams | None = None) -> Track:
    """The track with its swing's finish at ``finish_frame`` (the hands' stop,
    :func:`keypose_flow.detect.shaft.finish_from_motion`).

    The finish moved is the retained ``finish_key`` nearest ``finish_frame``; it keeps its hypothesis,
    place, heading and α. Nothing changes when it is farther than ``finish_window`` seconds away, or when
    ``finish_frame`` is not after the key before it (the top) or not before the key after it.

    Parameters
    ----------
    track : Track
        From :func:`link_golf` / :func:`time_top` (frame-sorted).
    finish_frame : int
    finish_key : int
        Index of the finish among the detector's key names.
    fps : float
    params : GolfParams, optional

    Returns
    -------
    Track
    """
    p = params or GolfParams()
    fr, key = np.asarray(track.frame, int), np.asarray(track.key, int)
    idx = np.flatnonzero(key == finish_key)
    if not len(idx):
        return track
    i = int(idx[np.argmin(np.abs(fr[idx] - finish_frame))])
    if abs(fr[i] - finish_frame) > p.finish_window * fps or fr[i] == finish_frame:
        return track
    if (i > 0 and finish_frame <= fr[i - 1]) or (i + 1 < len(fr) and finish_frame >= fr[i + 1]):
        return track
    frame = fr.copy()
    frame[i] = int(finish_frame)
    return replace(track, frame=frame,
                   message=track.message + f"; finish timed by the image at frame {int(finish_frame)} "
                                           f"(linked {int(fr[i])})")


def stance_heading(track: Track, first_key: int) -> Track:
    """The track with each swing's keys at one frame heading: the circular mean of the swing's keys'.

    The golfer's feet stay planted from the address to the finish, so the model frame's heading (the
    stance; the key postures' own turn is the model's ``key_heading_offset``) is one value per swing. Each
    retained key measures it with its template's view, 45° quantised (``views: eight``): where the camera
    looks between two views, the keys snap to either side (stress swings g00, g06, g10: one key 45° from
    the other two), and the mean of independent measurements of one angle is the better estimate.

    Parameters
    ----------
    track : Track
        Frame-sorted (:func:`link_golf`, :func:`time_top`); ``heading`` the keys' frame headings, radians.
    first_key : int
        Index of a swing's first key (the address) among the detector's key names: a swing starts at each
        such key that follows another key.

    Returns
    -------
    Track
        ``heading`` replaced per swing; everything else unchanged.
    """
    key = np.asarray(track.key, int)
    h = np.asarray(track.heading, float)
    if len(h) < 2:
        return track
    swing = np.cumsum((key == first_key) & np.r_[True, key[:-1] != first_key])
    out = h.copy()
    for s in np.unique(swing):
        m = swing == s
        z = np.exp(1j * h[m]).sum()
        if abs(z) > 1e-9:             # keys 180° apart have no mean: kept as they are
            out[m] = np.angle(z)
    return replace(track, heading=out)


def golf_trajectory(track: Track) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame trajectory of a golf track: the root stays at the mean position of each swing's key
    postures and only turns (heading interpolated between the keys)."""
    from keypose_flow.linking.common import interpolate_trajectory

    tf, txy, th = interpolate_trajectory(track.frame, track.ground_xy, track.heading)
    if len(track.frame):
        txy = np.broadcast_to(track.ground_xy.mean(0), txy.shape).copy()
    return tf, txy, th
