"""Initial motion between retained detections (step 6 of DESIGN.md).

Walking: between two consecutive detections ``a``, ``b`` (frames ``t_a < t_b``) the phase runs
linearly from the key phase of ``a`` to that of ``b`` plus a whole number of extra cycles, α is the
average of the two detections' α, and the root's ground position and heading are cubic splines through
all detections. The phase advance is ``d0 = (phase_b - phase_a) mod 1`` (one full cycle when both are
the same key posture); a gap much longer than the typical one means missed detections, and
``n = round(gap / F - d0)`` extra cycles are concatenated (at most ``max_extra_cycles``), with ``F``
the median number of frames per cycle over the gaps (``gap / d0``). When every gap is long (every other
detection missed) that median is two cycles; an independent count of the cycles in each gap — the
distance walked divided by the model's stride length (``cycles_hint``) — then sets ``F`` instead:
``F = median(gap / (d0 + round(hint - d0)))``.

Golf: the root stays where the detections put it (their mean ground position) and only turns about
the vertical axis (heading interpolated linearly between detections); the phase runs linearly from
one key posture to the next (never backwards: a new swing restarts from the key's phase), through the
``anchors`` between them (the impact seen in the image: the golfer of the real clip reaches it 27 % of
the way from the top to the finish, the training swings' model at 44 %, and a straight line from top
to finish kept his arms up through the downswing).

Golf, the whole clip (``golf_whole_clip``, default): a golf model that spans the stand before the address
and the follow-through after the finish (key phases inside (0, 1), :mod:`keypose_flow.mocap.cycles`) is
run on beyond the swing's detections at the swing's own rate — ``F = (t_last − t_first) / (φ_last −
φ_first)`` frames per unit of phase — backwards from the address into the stand down to μ = 0 and
forwards from the finish through the follow-through up to μ = 1; beyond, the model's end pose (the
stand, the relaxed finish) is held. Every frame is then valid (coverage 1); ``kind`` says which frames
are interpolated, extrapolated or held (the ``frame_kind`` of the poses artefact). A gap between two
swings is split at its middle: the first's follow-through, the second's stand.

Otherwise frames before the first and after the last detection hold the nearest valid values and are marked
``valid = False`` — except, for walking, up to ``extrapolate`` cycles beyond either end: there the phase
runs on at the track's mean rate (frames per cycle over the whole track), the root continues along the
path's end velocity, heading and α stay at their end values, and the frames are valid (the refiner fits
them to the video like any other).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import param

#: ``frame_kind`` codes of the poses artefact: how each frame's pose came about
REFINED, INTERPOLATED, HELD, EXTRAPOLATED = 0, 1, 2, 3

__all__ = ["REFINED", "INTERPOLATED", "HELD", "EXTRAPOLATED", "frame_kinds", "whole_clip_windows", "InitSettings", "InitialMotion", "interpolate_track", "phase_advances", "stride_cycles", "wrap_angle",
           "circular_mean"]


@dataclass
class InitSettings:
    """Settings of the initial motion (the ``initializer/interpolate`` stage's parameters)."""

    max_extra_cycles: int = param(2, "at most this many whole cycles added to a long gap (walking)")
    root_path: str = param("hermite", "walking root path through the detections: 'natural' cubic spline of "
                                      "the positions; cubic Hermite with tangents along the chord between "
                                      "the neighbouring detections ('chord', Catmull-Rom) or along the "
                                      "detections' headings ('hermite')", choices=("natural", "chord", "hermite"))
    extrapolate_cycles: float = param(1.0, "walking: cycles before the first and after the last detection that "
                                           "are extrapolated (phase at the track's rate, root along its end "
                                           "velocity) and refined like the rest (0: poses only between them)")
    cycles_from_stride: bool = param(True, "walking: count the cycles in each gap from the distance walked / "
                                           "the model's stride length as well as from the frames")
    golf_whole_clip: bool = param(True, "golf: every frame gets a pose — before the first and after the last "
                                        "detection the phase runs on at the swing's rate into the model's stand "
                                        "and follow-through, then holds its end pose; all frames valid "
                                        "(false: poses only between the first and last detection)")


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (radians) to (-pi, pi]."""
    a = np.asarray(a, float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def circular_mean(a: np.ndarray) -> float:
    """Mean direction of angles (radians)."""
    a = np.asarray(a, float)
    return float(np.arctan2(np.sin(a).mean(), np.cos(a).mean()))


@dataclass
class InitialMotion:
    """Per-frame motion parameters, T frames.

    Attributes
    ----------
    phase : ndarray of shape (T,)
        Phase μ in [0, 1].
    alpha : ndarray of shape (T, m)
    root_xy : ndarray of shape (T, 2)
        Ground position of the root, metres.
    heading : ndarray of shape (T,)
        Radians (continuous, not wrapped).
    valid : ndarray of shape (T,) bool
        Inside [first detection, last detection].
    window : ndarray of shape (T,) int
        Index of the detection pair (walking) or swing (golf) a frame belongs to; -1 outside (golf with
        ``golf_whole_clip``: the swing whose stand / follow-through it is).
    kind : ndarray of shape (T,) int8, optional
        Provenance of each frame's pose: :data:`INTERPOLATED` (between detections), :data:`HELD` (the
        nearest value or the model's end pose held), :data:`EXTRAPOLATED` (beyond the detections at the
        track's rate); a refiner turns the frames it fits into :data:`REFINED`. None: unknown.
    """

    phase: np.ndarray
    alpha: np.ndarray
    root_xy: np.ndarray
    heading: np.ndarray
    valid: np.ndarray
    window: np.ndarray
    kind: np.ndarray | None = None


def phase_advances(frames: np.ndarray, phases: np.ndarray, max_extra_cycles: int = InitSettings.max_extra_cycles,
                   cycles_hint: np.ndarray | None = None) -> np.ndarray:
    """Phase advance between consecutive detections of a periodic motion, in cycles.

    Parameters
    ----------
    frames : ndarray of shape (K,) int
        Detection frames, increasing.
    phases : ndarray of shape (K,)
        Key phase of each detection, in [0, 1).
    max_extra_cycles : int
        At most this many whole cycles are added to a long gap.
    cycles_hint : ndarray of shape (K - 1,), optional
        An independent estimate of the cycles in each gap (e.g. distance / stride length); non-finite
        entries are ignored. Sets the frames per cycle when given (see module doc).

    Returns
    -------
    ndarray of shape (K - 1,)
        ``d0 + n`` per gap (see module doc).
    """
    gaps = np.diff(np.asarray(frames, float))
    d0 = np.mod(np.diff(np.asarray(phases, float)), 1.0)
    d0 = np.where(d0 < 1e-6, 1.0, d0)
    if len(gaps) == 0:
        return d0
    F = np.median(gaps / d0)
    if cycles_hint is not None:
        hint = np.asarray(cycles_hint, float).reshape(-1)
        if hint.shape != gaps.shape:
            raise ValueError(f"phase_advances: cycles_hint has {hint.size} entries for {gaps.size} gaps")
        ok = np.isfinite(hint) & (hint > 0)
        if ok.any():
            whole = d0[ok] + np.clip(np.round(hint[ok] - d0[ok]), 0, max_extra_cycles)
            F = np.median(gaps[ok] / whole)
    n = np.clip(np.round(gaps / F - d0), 0, max_extra_cycles)
    return d0 + n


def _hermite_path(frames: np.ndarray, xy: np.ndarray, heading: np.ndarray | None, t: np.ndarray) -> np.ndarray:
    """Ground path (len(t), 2) through ``xy (K, 2)`` at ``frames (K,)``: a cubic Hermite curve whose
    tangent at each detection points along ``heading`` (radians), or, with ``heading`` None, along the
    chord between its neighbours (Catmull–Rom; one-sided at the ends); speeds from the neighbouring
    chords (metres per frame)."""
    f = frames.astype(float)
    v = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(f)
    speed = np.concatenate([v[:1], 0.5 * (v[1:] + v[:-1]), v[-1:]])
    if heading is None:
        i = np.arange(len(f))
        d = xy[np.minimum(i + 1, len(f) - 1)] - xy[np.maximum(i - 1, 0)]
        direction = np.arctan2(d[:, 1], d[:, 0])
    else:
        direction = heading
    tangent = speed[:, None] * np.stack([np.cos(direction), np.sin(direction)], axis=1)
    from scipy.interpolate import CubicHermiteSpline  # lazy: not needed to decide a stage is cached
    return CubicHermiteSpline(f, xy, tangent, axis=0)(t)


def _spline(frames: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    if len(frames) == 1:
        return np.repeat(values[:1], len(t), axis=0)
    if len(frames) == 2:
        s = (t - frames[0]) / (frames[1] - frames[0])
        return values[0] + s[:, None] * (values[1] - values[0]) if values.ndim == 2 else \
            values[0] + s * (values[1] - values[0])
    from scipy.interpolate import CubicSpline  # lazy: not needed to decide a stage is cached
    return CubicSpline(frames, values, axis=0, bc_type="natural")(t)


def interpolate_track(frames: np.ndarray, ground_xy: np.ndarray, heading: np.ndarray,
                      alpha: np.ndarray, key: np.ndarray, key_phases: np.ndarray, n_frames: int,
                      periodic: bool = True, settings: InitSettings | None = None,
                      cycles_hint: np.ndarray | None = None, anchors: list | None = None) -> InitialMotion:
    """Interpolate the retained detections of a track into per-frame motion parameters.

    Parameters
    ----------
    frames : ndarray of shape (K,) int
        Frames of the retained detections (any order; sorted here). K >= 1.
    ground_xy : ndarray of shape (K, 2)
        Ground positions, metres.
    heading : ndarray of shape (K,)
        Headings, radians.
    alpha : ndarray of shape (K, m)
        Motion-model coefficients of the detections.
    key : ndarray of shape (K,) int
        Key-posture index of each detection (into ``key_phases``).
    key_phases : ndarray of shape (n_keys,)
        Phase of every key posture (motion model ``key_phases``).
    n_frames : int
        T, frames of the video.
    periodic : bool
        True for walking (cycles), False for golf (root fixed, turning about z only).
    settings : InitSettings, optional
        ``max_extra_cycles`` (:func:`phase_advances`); ``root_path``: walking root path through the
        detections, a natural cubic spline of the positions or a cubic Hermite curve whose tangent at each
        detection points along its heading (``hermite``) or along the chord between its neighbours
        (``chord``), speeds from the neighbouring chords; ``extrapolate_cycles``: walking, two or more
        detections, cycles beyond the first and last detection that are extrapolated and valid (0: none).
    cycles_hint : ndarray of shape (K - 1,), optional
        Cycles in each gap between the (frame-sorted) detections, see :func:`phase_advances`.
    anchors : list of (frame, phase), optional
        Golf: further points the phase passes through between two detections (the impact seen in the
        image, :func:`keypose_flow.motion_model.golf_impact_phase`); one that does not lie strictly
        between two detections of increasing phase, in order, is ignored.

    Returns
    -------
    InitialMotion
    """
    s = settings if settings is not None else InitSettings()
    if periodic and s.root_path not in ("natural", "hermite", "chord"):
        raise ValueError(f"interpolate_track: root_path must be 'natural', 'hermite' or 'chord', got "
                         f"{s.root_path!r}")
    d = _Detections.sorted(frames, ground_xy, heading, alpha, key, key_phases, n_frames)
    if periodic:
        return _walking_motion(d, n_frames, s, cycles_hint)
    return _golf_motion(d, n_frames, s.golf_whole_clip, anchors)


@dataclass
class _Detections:
    """Frame-sorted detections: frames (K,), xy (K, 2), unwrapped heading (K,), alpha (K, m), key phase (K,)."""

    frames: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    alpha: np.ndarray
    phase: np.ndarray

    @classmethod
    def sorted(cls, frames, ground_xy, heading, alpha, key, key_phases, n_frames: int) -> "_Detections":
        frames = np.asarray(frames, int)
        if len(frames) == 0:
            raise ValueError("interpolate_track: the track has no retained detection; the linker must "
                             "keep at least one")
        order = np.argsort(frames, kind="stable")
        frames = frames[order]
        if np.any(np.diff(frames) == 0):
            raise ValueError(f"interpolate_track: two detections share a frame ({frames}); the track must "
                             "keep at most one detection per frame")
        if frames[0] < 0 or frames[-1] >= n_frames:
            raise ValueError(f"interpolate_track: detection frames {frames[[0, -1]]} outside [0, {n_frames})")
        return cls(frames=frames, xy=np.asarray(ground_xy, float)[order],
                   heading=np.unwrap(np.asarray(heading, float)[order]), alpha=np.asarray(alpha, float)[order],
                   phase=np.asarray(key_phases, float)[np.asarray(key, int)[order]])

    def gap(self, i: int, t: np.ndarray) -> np.ndarray:
        """(T,) bool: frames of the gap after detection i (the last gap includes its end)."""
        ta, tb = self.frames[i], self.frames[i + 1]
        return (t >= ta) & (t < tb) if i < len(self.frames) - 2 else (t >= ta) & (t <= tb)


def _walking_motion(d: _Detections, n_frames: int, s: InitSettings, cycles_hint) -> InitialMotion:
    """Walking: phase through the key phases plus whole cycles, α per gap, spline root path and heading."""
    frames, K = d.frames, len(d.frames)
    t = np.arange(n_frames)
    tc = np.clip(t, frames[0], frames[-1]).astype(float)
    phase = np.full(n_frames, d.phase[0])
    A = np.repeat(d.alpha[:1], n_frames, axis=0)
    window = np.full(n_frames, -1)
    adv = phase_advances(frames, d.phase, s.max_extra_cycles, cycles_hint)
    if s.root_path != "natural" and K >= 2:
        root_xy = _hermite_path(frames, d.xy, d.heading if s.root_path == "hermite" else None, tc)
    else:
        root_xy = _spline(frames, d.xy, tc)
    head = _spline(frames, d.heading, tc)
    for i in range(K - 1):
        sel = d.gap(i, t)
        u = (t[sel] - frames[i]) / (frames[i + 1] - frames[i])
        phase[sel] = np.mod(d.phase[i] + u * adv[i], 1.0)
        A[sel] = 0.5 * (d.alpha[i] + d.alpha[i + 1])
        window[sel] = i
    phase[t > frames[-1]] = d.phase[-1]
    A[t > frames[-1]] = A[frames[-1]] if K > 1 else d.alpha[-1]
    A[t < frames[0]] = A[frames[0]]
    valid = (t >= frames[0]) & (t <= frames[-1])
    if s.extrapolate_cycles > 0 and K >= 2:
        head = head.copy()
        n = _extrapolate(frames, adv, s.extrapolate_cycles, root_xy, phase, head)
        valid = (t >= frames[0] - n) & (t <= frames[-1] + n)
    if K == 1:
        window[frames[0]] = 0
    inside = (t >= frames[0]) & (t <= frames[-1])
    kind = np.where(inside, INTERPOLATED, np.where(valid, EXTRAPOLATED, HELD)).astype(np.int8)
    return InitialMotion(phase=phase, alpha=A.reshape(n_frames, d.alpha.shape[1]), root_xy=root_xy, heading=head,
                         valid=valid, window=window, kind=kind)


def _extrapolate(frames: np.ndarray, adv: np.ndarray, cycles: float, root_xy: np.ndarray, phase: np.ndarray,
                 head: np.ndarray) -> int:
    """Continue the walk ``cycles`` cycles beyond either end detection, in place: phase at the track's
    mean rate, root along the end velocity, heading held. Returns the frames added on each side."""
    t = np.arange(len(phase))
    F = (frames[-1] - frames[0]) / float(np.sum(adv))      # frames per cycle over the track
    n = int(round(cycles * F))
    for end, sgn, sel in ((frames[0], -1, (t < frames[0]) & (t >= frames[0] - n)),
                          (frames[-1], 1, (t > frames[-1]) & (t <= frames[-1] + n))):
        if not sel.any():
            continue
        dt = (t[sel] - end).astype(float)                  # signed frames from the end detection
        nb = end - sgn                                      # the neighbouring frame inside the track
        v = (root_xy[end] - root_xy[nb]) * sgn              # m per frame, pointing forward in time
        root_xy[sel] = root_xy[end] + dt[:, None] * v[None, :]
        phase[sel] = np.mod(phase[end] + dt / F, 1.0)
        head[sel] = head[end]
    return n


def _golf_motion(d: _Detections, n_frames: int, whole_clip: bool = True, anchors=None) -> InitialMotion:
    """Golf: the root at the detections' mean position, heading linear between detections, phase from one
    key posture to the next (a new swing restarts), one α per swing; with ``whole_clip`` the phase runs on
    before the first and after the last detection at the swing's rate (module docstring)."""
    frames, K, ph = d.frames, len(d.frames), d.phase
    t = np.arange(n_frames)
    tc = np.clip(t, frames[0], frames[-1])
    phase = np.full(n_frames, ph[0])
    A = np.repeat(d.alpha[:1], n_frames, axis=0)
    window = np.full(n_frames, -1)
    kind = np.full(n_frames, HELD, np.int8)
    root_xy = np.repeat(d.xy.mean(axis=0, keepdims=True), n_frames, axis=0)
    head = np.interp(tc, frames, d.heading)
    swing = 0
    for i in range(K - 1):
        sel = d.gap(i, t)
        if ph[i + 1] > ph[i]:
            kf, kp = [frames[i]], [ph[i]]
            for fa, pa in sorted(anchors or []):
                if kf[-1] < fa < frames[i + 1] and kp[-1] < pa < ph[i + 1]:
                    kf.append(fa)
                    kp.append(pa)
            phase[sel] = np.interp(t[sel], kf + [frames[i + 1]], kp + [ph[i + 1]])
            kind[sel] = INTERPOLATED
        else:                         # a new swing starts at detection i + 1
            phase[sel] = ph[i]
            swing += 1
        window[sel] = swing
    # one α per swing: the mean of its detections
    sw_of_det = np.concatenate([[0], np.cumsum(np.diff(ph) <= 0)]) if K > 1 else np.zeros(1, int)
    for s_id in np.unique(sw_of_det):
        A[window == s_id] = d.alpha[sw_of_det == s_id].mean(axis=0)
    phase[t > frames[-1]] = ph[-1]
    if K > 1:
        A[t > frames[-1]] = A[frames[-1]]
        A[t < frames[0]] = A[frames[0]]
    if K == 1:
        window[frames[0]] = 0
    kind[frames] = INTERPOLATED
    valid = (t >= frames[0]) & (t <= frames[-1])
    if whole_clip and K > 1:
        _golf_ends(d, sw_of_det, t, phase, kind, window)
        valid = np.ones(n_frames, bool)
    return InitialMotion(phase=phase, alpha=A.reshape(n_frames, d.alpha.shape[1]), root_xy=root_xy, heading=head,
                         valid=valid, window=window, kind=kind)


def _golf_ends(d: _Detections, swing_of: np.ndarray, t: np.ndarray, phase: np.ndarray, kind: np.ndarray,
               window: np.ndarray) -> None:
    """In place: the stand before each swing's first detection and the follow-through after its last run
    at the swing's rate (frames per unit of phase over its detections) down to μ = 0 / up to μ = 1, then
    hold; a gap between two swings is split at its middle. Marks them EXTRAPOLATED / HELD."""
    frames, ph = d.frames, d.phase
    n_sw = int(swing_of.max()) + 1
    first = [int(np.flatnonzero(swing_of == s)[0]) for s in range(n_sw)]
    last = [int(np.flatnonzero(swing_of == s)[-1]) for s in range(n_sw)]
    rates = []
    for a, b in zip(first, last):
        rates.append((frames[b] - frames[a]) / (ph[b] - ph[a]) if b > a and ph[b] > ph[a] else np.nan)
    ok = np.isfinite(rates)
    if not ok.any():
        return
    rates = np.where(ok, rates, np.nanmedian(rates))
    for s in range(n_sw):
        a, b, F = first[s], last[s], rates[s]
        lo = 0 if s == 0 else (frames[last[s - 1]] + frames[a]) // 2 + 1
        hi = len(t) - 1 if s == n_sw - 1 else (frames[b] + frames[first[s + 1]]) // 2
        for sel, mu in (((t >= lo) & (t < frames[a]), ph[a] - (frames[a] - t) / F),
                        ((t > frames[b]) & (t <= hi), ph[b] + (t - frames[b]) / F)):
            if not sel.any():
                continue
            m = np.clip(mu[sel], 0.0, 1.0)
            phase[sel] = m
            kind[sel] = np.where((m > 0.0) & (m < 1.0), EXTRAPOLATED, HELD)
            window[sel] = s


def frame_kinds(n_frames: int, kind: np.ndarray | None, refined: list[tuple[int, int]] | None = None
                ) -> np.ndarray:
    """The ``frame_kind`` (T,) int8 of a poses artefact.

    Parameters
    ----------
    n_frames : int
        T.
    kind : ndarray of shape (T,) or None
        The initial motion's kinds (None: all :data:`INTERPOLATED`).
    refined : list of (t_a, t_b), optional
        Inclusive frame ranges a refiner fitted to the video: their :data:`INTERPOLATED` frames become
        :data:`REFINED`; held and extrapolated frames keep their mark (they were fitted, but their phase
        is still the extrapolation's or the model's end).

    Returns
    -------
    ndarray of shape (T,) int8
    """
    k = np.full(n_frames, INTERPOLATED, np.int8) if kind is None else np.asarray(kind, np.int8).copy()
    if k.shape != (n_frames,):
        raise ValueError(f"frame_kinds: kind has shape {k.shape}, expected ({n_frames},)")
    for ta, tb in refined or []:
        sl = slice(int(ta), int(tb) + 1)
        k[sl] = np.where(k[sl] == INTERPOLATED, REFINED, k[sl])
    return k


def whole_clip_windows(windows: list[tuple[int, int]], valid: np.ndarray) -> list[tuple[int, int]]:
    """Golf refinement windows (one per swing, first to last detection) grown over the valid frames
    around them: the first from the first valid frame, the last to the last, a gap between two swings
    split at its middle (as :func:`interpolate_track` splits it), so the stand and the follow-through
    are fitted with their swing's α.

    Parameters
    ----------
    windows : list of (t_a, t_b)
        Inclusive frame ranges, in time order (``keypose_flow.refine.windows.track_windows``).
    valid : ndarray of shape (T,) bool
        Frames with a pose.

    Returns
    -------
    list of (t_a, t_b)
    """
    v = np.flatnonzero(np.asarray(valid, bool))
    if not windows or not len(v):
        return list(windows)
    out = []
    for i, (a, b) in enumerate(windows):
        lo = int(v[0]) if i == 0 else (windows[i - 1][1] + a) // 2 + 1
        hi = int(v[-1]) if i == len(windows) - 1 else (b + windows[i + 1][0]) // 2
        inside = v[(v >= lo) & (v <= hi)]
        out.append((min(int(a), int(inside[0])) if len(inside) else int(a),
                    max(int(b), int(inside[-1])) if len(inside) else int(b)))
    return out


def stride_cycles(frames: np.ndarray, ground_xy: np.ndarray, stride: np.ndarray,
                  min_stride: float = 0.2) -> np.ndarray:
    """Cycles walked between consecutive detections: ground distance / stride length.

    Parameters
    ----------
    frames : ndarray of shape (K,) int
        Detection frames (any order; the gaps are those of the frame-sorted detections).
    ground_xy : ndarray of shape (K, 2)
        Their ground positions, metres.
    stride : ndarray of shape (K - 1,)
        The motion model's stride length for each gap (e.g. at the mean α of its two ends), metres.
    min_stride : float
        Strides shorter than this (standing, turning on the spot) give NaN: no hint.

    Returns
    -------
    ndarray of shape (K - 1,)
    """
    order = np.argsort(np.asarray(frames), kind="stable")
    xy = np.asarray(ground_xy, float)[order]
    d = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    stride = np.asarray(stride, float).reshape(-1)
    return np.where(stride >= min_stride, d / np.maximum(stride, 1e-9), np.nan)
