"""Golf: the best ordered address -> (top) -> finish of each swing.

A swing is a chain of hypotheses of the keys in ``order`` (e.g. address, top, finish) with increasing
frames, gaps within [min, max] seconds, the same place on the ground (within ``max_distance``) and the same
heading (within ``max_heading_change``). The middle keys are optional at a penalty. The chain maximising
Σ [reward + w log(b / b_med)] is found by a small dynamic programme over the ordered keys (vectorised over
hypothesis pairs); further swings are extracted from the frames the earlier ones do not cover.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from keypose_flow.linking.common import Track, wrap_angle

__all__ = ["GolfParams", "link_golf"]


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
    max_heading_change : float
        Heading change allowed between keys, radians.
    skip_penalty : float
        Log penalty for a missing middle key.
    reward, score_weight : float
        Per-key log reward and weight of log(b / median b).
    max_swings : int
    min_swing_score : float
        A further swing is kept only if its objective exceeds this.
    """

    order: list = field(default_factory=lambda: ["address", "top", "finish"])
    min_gap: float = 0.2
    max_gap: float = 4.0
    max_distance: float = 0.5
    max_heading_change: float = np.deg2rad(50.0)
    skip_penalty: float = 3.0
    reward: float = 4.0
    score_weight: float = 1.0
    max_swings: int = 1
    min_swing_score: float = 0.0


def _best_chain(cands: list[np.ndarray], frame, xy, heading, e, fps, p: GolfParams):
    """DP over the ordered keys; returns (score, list of hypothesis indices) or (-inf, [])."""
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


def link_golf(hyp: dict, ground_xy: np.ndarray, heading: np.ndarray, fps: float,
              key_names: list, params: GolfParams | None = None) -> Track:
    """Pair the start and end key postures of each swing (arguments as
    :func:`keypose_flow.linking.viterbi.link_viterbi`, plus the detector's ``key_names``)."""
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
    e = np.where(ok, p.reward + p.score_weight * np.log(np.maximum(score, 1e-300) / b_med), -np.inf)
    order = [names.index(k) for k in p.order if k in names]
    available = ok.copy()
    chosen, total = [], 0.0
    for s in range(max(p.max_swings, 1)):
        cands = [np.flatnonzero(available & (key == k)) for k in order]
        best, chain = _best_chain(cands, frame, ground_xy, heading, e, fps, p)
        if not chain or (s > 0 and best < p.min_swing_score):
            break
        chosen.extend(chain)
        total += best
        span = (frame >= frame[chain[0]]) & (frame <= frame[chain[-1]])
        available &= ~span
    sel = np.array(sorted(chosen, key=lambda i: frame[i]), int)
    tr = Track.from_selection(sel, heading[sel] if len(sel) else np.zeros(0), hyp, ground_xy, total,
                              f"golf_pair: {len(sel)} key postures retained")
    return tr


def golf_trajectory(track: Track) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame trajectory of a golf track: the root stays at the mean position of each swing's key
    postures and only turns (heading interpolated between the keys)."""
    from keypose_flow.linking.common import interpolate_trajectory

    tf, txy, th = interpolate_trajectory(track.frame, track.ground_xy, track.heading)
    if len(track.frame):
        txy = np.broadcast_to(track.ground_xy.mean(0), txy.shape).copy()
    return tf, txy, th
