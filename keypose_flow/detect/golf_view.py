"""Golf: a key posture's view between the bank's views, from the chamfer costs of the neighbouring views.

The golf bank renders each key posture from eight virtual cameras 45° apart (``views: eight``), so a
matched template says the golfer's heading only to the nearest view: on the stress swings the linked keys'
frame headings were 14° off on average (mean |error| over 23 swings × 3 keys), and that error followed the
camera's azimuth distance to the nearest view (correlation 0.86, docs/notes/2026-12-18d-golf.md). The
templates of the two neighbouring views (the same key posture, training sample, elevation and scale) are
matched at the same place too (:func:`keypose_flow.detect.anchor.refine_one`: anchor and scale refined on
the frame's own distance images), and the view is interpolated between the three.

The oriented chamfer distance grows about linearly with a silhouette's misalignment, so the costs over
the view angle are fitted with a V, not a parabola: with ``c₋, c₀, c₊`` the costs of the views at
``−s, 0, +s`` and ``c(θ) = a + k |θ − δ|``,

    A = c₋ − c₊ = 2 k δ,    B = (c₋ + c₊) / 2 − c₀ = k (s − |δ|),    δ / s = A / (2 B + |A|),

clipped to ±½ (beyond the midpoint the neighbour would have matched better). Offline on the stress swings'
linked keys (main 800ba36's hypotheses, 23 swings, every key): mean |frame-heading error| 14.1° → 7.1°
(a parabola through the three costs: 7.8°).
"""
from __future__ import annotations

import numpy as np

from .anchor import refine_one
from .templates import TemplateBank

__all__ = ["view_offset", "neighbour_templates"]


def neighbour_templates(bank: TemplateBank, template: int) -> tuple[int, int, float] | None:
    """The templates of the views either side of ``template`` (same key, sample, elevation and scale).

    Returns
    -------
    (minus, plus, step) or None
        Template indices of the view at ``−step`` and at ``+step`` radians of view angle, and ``step``;
        None when either neighbour is missing or the two are not equally far (an uneven view set).
    """
    t = int(template)
    same = ((bank.key == bank.key[t]) & (bank.scale == bank.scale[t]) & (bank.sample == bank.sample[t])
            & np.isclose(bank.elevation, bank.elevation[t]))
    angles = np.asarray(bank.view_angles, float)          # radians
    nv = len(angles)
    if nv < 3:
        return None
    v = int(bank.view[t])
    found = []
    for w in ((v - 1) % nv, (v + 1) % nv):
        c = np.flatnonzero(same & (bank.view == w))
        if not len(c):
            return None
        found.append(int(c[0]))
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi
    d_minus = float(wrap(angles[(v - 1) % nv] - angles[v]))
    d_plus = float(wrap(angles[(v + 1) % nv] - angles[v]))
    if not (d_minus < 0 < d_plus and np.isclose(-d_minus, d_plus, atol=1e-6)):
        return None
    return found[0], found[1], d_plus


def view_offset(D: np.ndarray, bank: TemplateBank, template: int, x: float, y: float, tau: float,
                gamma: float = 0.5, r_min: float = 0.8, r_max: float = 1.35) -> tuple[float, np.ndarray]:
    """View-angle offset of a match from its template's view (module docstring).

    Parameters
    ----------
    D : ndarray of shape (3 · n_bins, H, W), float32
        The oriented truncated distance images of frames t−1, t, t+1, slot by slot (as
        :func:`keypose_flow.detect.anchor.refine_one`), pixels of the frames the bank was matched on.
    bank : TemplateBank
        With the weights the detector used.
    template : int
        The match's template.
    x, y : float
        The match's ground anchor, pixels of ``D``.
    tau, gamma, r_min, r_max : float
        As :func:`keypose_flow.detect.anchor.refine_one` (the detector's ``tau``, ``anchor_gamma``,
        ``anchor_r_min``, ``anchor_r_max``).

    Returns
    -------
    offset : float
        Radians to add to the template's view angle, within ± half the views' spacing; 0.0 when the
        bank has no even neighbours for it or the costs have no minimum at the template's view.
    costs : ndarray of shape (3,)
        ``c₋, c₀, c₊`` (scale-normalised chamfer distances, pixels); NaN when not computed.
    """
    nb = neighbour_templates(bank, template)
    costs = np.full(3, np.nan)
    if nb is None:
        return 0.0, costs
    p = bank.points
    xi, yi = int(round(float(x))), int(round(float(y)))
    for j, t in enumerate((nb[0], int(template), nb[1])):
        a, b = p.start[t], p.start[t + 1]
        costs[j] = refine_one(D, p.dx[a:b], p.dy[a:b], p.channel[a:b], p.weight[a:b], xi, yi, tau, gamma,
                              r_min, r_max)[3]
    cm, c0, cp = costs
    A, B = cm - cp, 0.5 * (cm + cp) - c0
    if not np.all(np.isfinite(costs)):
        return 0.0, costs
    if B <= 0:                      # a neighbour fits as well as the template's own view: the midpoint
        frac = 0.5 * float(np.sign(A))
    else:
        frac = float(np.clip(A / (2.0 * B + abs(A)), -0.5, 0.5))
    return frac * nb[2], costs
