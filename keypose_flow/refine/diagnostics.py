"""What the refiners report about their result: per-window outcomes of the optimisation (from the
optimisers' status and traces) and the image support of the refined body.

Both return :class:`Finding` values (code, message, details); a stage turns each into one diagnostic
(``ctx.warn(f.code, f.message, **f.details)``), so there is at most one diagnostic per kind per run.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..params import param
from .labels import person_masks
from .seen import background_seen_chunks
from .visibility import foreground_support, low_support_runs

__all__ = ["DiagnosticSettings", "Finding", "WindowOutcomes", "window_outcomes", "image_support",
           "ALPHA_BOUND"]

#: α further than this many sqrt(eigenvalue) from its prior counts as on the model's plausible bound
ALPHA_BOUND = 3.0


@dataclass
class DiagnosticSettings:
    """Thresholds of the refiners' diagnostics (their stages' parameters)."""

    min_improvement: float = param(0.01, "diagnostic: a window whose objective improved by less than this "
                                         "fraction of |L(start)| counts as ending near its start")
    support_threshold: float = param(30.0, "diagnostic: a pixel differs from the background when its largest "
                                           "channel difference exceeds this, grey levels")
    support_ratio: float = param(0.55, "diagnostic: frames whose image support is below this times the median "
                                       "are reported")
    support_min_frames: int = param(3, "diagnostic: shortest run of unsupported frames reported")
    support_good: float = param(0.22, "diagnostic: a low-support run whose every frame reaches this is not "
                                      "reported (the body clearly stands out throughout: a dip below the clip's "
                                      "median there is the background's colour, not a lost pose; walking_park "
                                      "7-19: 0.24-0.37); a run that dips below it is reported whole")
    support_seen: bool = param(True, "diagnostic: judge the support only on body pixels whose background was "
                                     "seen (not covered by her in half the background's frames: a following "
                                     "camera, a walk along the line of sight, the clip's ends); false: all")


@dataclass
class Finding:
    """One diagnostic: machine-readable ``code``, a ``message`` saying what to do, and ``details``."""

    code: str
    message: str
    details: dict = field(default_factory=dict)


@dataclass
class WindowOutcomes:
    """Per-window outcome of a track's refinement (arrays of length n windows).

    Attributes
    ----------
    windows : list of (t_a, t_b)
    improvement : ndarray of shape (n,)
        ``(L(start) - L(end)) / max(|L(start)|, 1)``; 0 where either is not finite.
    failed : ndarray of shape (n,) bool
        No finite objective value.
    near_start : ndarray of shape (n,) bool
        Improved by less than ``min_improvement`` (and not failed).
    at_cap : ndarray of shape (n,) bool
        The optimiser's evaluation budget ran out (``RefineResult.budget_exhausted``; 8 evaluations or more).
    still_improving : ndarray of shape (n,) bool
        At the cap, and the last quarter of the evaluations brought more than 10 % of the window's gain.
    on_bound : ndarray of shape (n,) bool
        Refined α more than :data:`ALPHA_BOUND` sqrt(eigenvalue) from its prior.
    methods, budgets : list
        Per window: the optimiser and its evaluation budget (for the messages).
    """

    windows: list
    improvement: np.ndarray
    failed: np.ndarray
    near_start: np.ndarray
    at_cap: np.ndarray
    still_improving: np.ndarray
    on_bound: np.ndarray
    min_improvement: float
    methods: list = field(default_factory=list)
    budgets: list = field(default_factory=list)

    def summary(self) -> dict:
        """``improvement``, ``at_cap``, ``still_improving``, ``on_bound`` arrays."""
        return {"improvement": self.improvement, "at_cap": self.at_cap,
                "still_improving": self.still_improving, "on_bound": self.on_bound}

    def _where(self, mask: np.ndarray) -> list[str]:
        return [f"{self.windows[k][0]}..{self.windows[k][1]}" for k in np.flatnonzero(mask)]

    def findings(self) -> list[Finding]:
        """At most one finding per kind: ``refine_failed``, ``refine_near_start``,
        ``refine_budget_exhausted``, ``refine_on_bound``."""
        n = len(self.windows)
        out = []
        if self.failed.any():
            out.append(Finding("refine_failed", f"{int(self.failed.sum())} of {n} windows: no finite objective "
                               "value; the initial motion is kept there", {"windows": self._where(self.failed)}))
        if self.near_start.any():
            out.append(Finding(
                "refine_near_start", f"{int(self.near_start.sum())} of {n} windows improved the objective by "
                f"less than {100 * self.min_improvement:g} % of its start value: the refinement stayed at the "
                "initialisation (weak image evidence, or already at a minimum)",
                {"windows": self._where(self.near_start),
                 "improvement": [float(v) for v in self.improvement[self.near_start]]}))
        if self.still_improving.any():
            k = int(np.flatnonzero(self.still_improving)[0])
            out.append(Finding(
                "refine_budget_exhausted", f"{int(self.still_improving.sum())} of {n} windows stopped at the "
                f"{self.methods[k]} evaluation cap ({self.budgets[k]}) while still improving (the last quarter "
                "of the evaluations brought > 10 % of the gain): raise maxfev",
                {"windows": self._where(self.still_improving)}))
        if self.on_bound.any():
            out.append(Finding(
                "refine_on_bound", f"{int(self.on_bound.sum())} of {n} windows ended with α more than "
                f"{ALPHA_BOUND:g} sqrt(eigenvalue) from its prior (outside the motion model's plausible range)",
                {"windows": self._where(self.on_bound)}))
        return out


def window_outcomes(results, windows, alpha: np.ndarray, alpha_prior: np.ndarray, eigenvalues: np.ndarray,
                    min_improvement: float) -> WindowOutcomes:
    """Classify each window's optimisation from its :class:`~.result.RefineResult`.

    Parameters
    ----------
    results : list of RefineResult
        One per window, with ``trace``, ``fun``, ``status`` (``budget_exhausted``).
    windows : list of (t_a, t_b)
        The same windows.
    alpha : ndarray of shape (T, m)
        Refined α per frame (read at each window's first frame).
    alpha_prior : ndarray of shape (T, m)
        Initial α per frame (the prior's centre).
    eigenvalues : ndarray of shape (m,)
        The motion model's eigenvalues.
    min_improvement : float
        Relative improvement below which a window counts as ending near its start.

    Returns
    -------
    WindowOutcomes
    """
    n = len(results)
    rel = np.zeros(n)
    at_cap = np.zeros(n, bool)
    still = np.zeros(n, bool)
    bound = np.zeros(n, bool)
    failed = np.zeros(n, bool)
    sd = np.sqrt(np.maximum(np.asarray(eigenvalues, float), 1e-12))
    for k, r in enumerate(results):
        tr = np.asarray(r.trace, float)
        f0 = float(tr[0]) if len(tr) else np.nan
        rel[k] = (f0 - r.fun) / max(abs(f0), 1.0) if np.isfinite(f0) and np.isfinite(r.fun) else 0.0
        failed[k] = not np.isfinite(r.fun)
        if r.budget_exhausted and len(tr) >= 8:
            at_cap[k] = True
            best = np.minimum.accumulate(np.where(np.isfinite(tr), tr, np.inf))
            gain_total = best[0] - best[-1]
            gain_last = best[int(0.75 * len(best))] - best[-1]
            still[k] = gain_total > 0 and gain_last > 0.1 * gain_total
        t_a = windows[k][0]
        bound[k] = bool(np.any(np.abs(np.asarray(alpha)[t_a] - np.asarray(alpha_prior)[t_a]) > ALPHA_BOUND * sd))
    return WindowOutcomes(windows=list(windows), improvement=rel, failed=failed,
                          near_start=(rel < min_improvement) & ~failed, at_cap=at_cap, still_improving=still,
                          on_bound=bound, min_improvement=float(min_improvement),
                          methods=[r.method for r in results], budgets=[int(r.budget) for r in results])


def image_support(frames: np.ndarray, backgrounds: np.ndarray | None, joints: np.ndarray, valid: np.ndarray,
                  body, cameras, settings: DiagnosticSettings) -> tuple[np.ndarray, list[Finding]]:
    """Foreground support (T,) of the body of the poses, and a ``weak_image_support`` finding for runs of
    frames where it covers mostly background (:mod:`.visibility`).

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8
    backgrounds : ndarray of shape (T, H, W, 3) uint8, or None
        Without backgrounds (or of another length) the support is NaN and nothing is found.
    joints : ndarray of shape (T, B, 3)
        World joints of the poses, metres.
    valid : ndarray of shape (T,) bool
    body : BodyModel
    cameras : list of Camera, length T
    settings : DiagnosticSettings
        ``support_threshold``, ``support_ratio``, ``support_min_frames``.

    Returns
    -------
    support : ndarray of shape (T,)
    findings : list of Finding
    """
    T, H, W = frames.shape[:3]
    if backgrounds is None or len(backgrounds) != T:
        return np.full(T, np.nan), []
    n = T if T <= 128 else 128   # a long clip in chunks of frames: its masks are never all in memory
    # the runs are judged on the body pixels whose background was seen (.seen; support_seen); the
    # support returned (the poses' image_support, check/sanity's absolute floor) stays the whole body's
    seen = background_seen_chunks(joints, valid, body, cameras, (H, W)) if settings.support_seen else None
    parts, judged_parts = [], []
    for a in range(0, T, max(n, 1)):
        m = person_masks(joints if n == T else joints[a:a + n], np.asarray(valid[a:a + n], bool),
                         body, cameras if n == T else cameras[a:a + n], (H, W), radius_scale=1.0, margin_px=0)
        parts.append(foreground_support(frames[a:a + n], backgrounds[a:a + n], m, settings.support_threshold,
                                        ring=(4, 14)))
        if seen is not None:
            judged_parts.append(foreground_support(frames[a:a + n], backgrounds[a:a + n], m,
                                                   settings.support_threshold, ring=(4, 14),
                                                   seen=seen(a, min(T, a + n))))
    support = np.concatenate(parts) if T else np.zeros(0)
    judged = np.concatenate(judged_parts) if seen is not None and T else support
    runs, med = low_support_runs(judged, settings.support_ratio, settings.support_min_frames)
    # a dip that stands out clearly in every frame is a good fit against a background of similar colour;
    # a dip that goes below support_good anywhere is one occlusion episode and is reported whole (its
    # edges, where the person re-appears, stand out more than its core)
    runs = [(a, b) for a, b in runs if not np.all(judged[a:b + 1] >= settings.support_good)]
    # frames with a body whose background behind it was never seen cannot be judged: say how many
    posed = np.asarray(valid, bool) & np.isfinite(support)
    blind = int(np.sum(posed & ~np.isfinite(judged)))
    unjudged = [] if blind < max(settings.support_min_frames, 0.5 * posed.sum()) else [Finding(
        "image_support_not_judged",
        f"in {blind} of {int(posed.sum())} frames with a pose the background behind the person was never "
        "seen (a camera following her, a walk along the line of sight, the clip's ends): image support "
        "cannot tell there whether the poses sit on the person (weak_image_support judges the rest)",
        {"not_judged": blind, "posed": int(posed.sum())})]
    if not runs:
        return support, unjudged
    where = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs)
    low = np.nanmean(np.concatenate([judged[a:b + 1] for a, b in runs]))
    return support, [Finding(
        "weak_image_support",
        f"in frames {where} the recovered body stands out from the background by {100 * low:.0f}% "
        f"(median over the video {100 * med:.0f}%): the person is occluded or out of view there, or the "
        "poses do not sit on the person; poses in those frames rest on the motion model alone"
        + (f" ({blind} of {int(posed.sum())} frames with a pose not judged: the background behind her was "
           "never seen)" if blind else ""),
        {"frames": [[int(a), int(b)] for a, b in runs], "support": round(float(low), 3),
         "median_support": round(med, 3), "not_judged": blind, "posed": int(posed.sum())})] + unjudged

