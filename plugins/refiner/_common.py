"""What the two refiner stages share: ports, parameters, and the run over a track's windows."""
from __future__ import annotations

import time

import numpy as np

from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Stage

from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.initialize import InitialMotion
from keypose_flow.refine.labels import person_masks
from keypose_flow.refine.visibility import foreground_support, low_support_runs
from keypose_flow.refine.poses import poses_artefact, reference_root_xy
from keypose_flow.refine.windows import end_windows, refine_track, track_windows

INPUTS = {
    "scene": "frames (T, H, W, 3) uint8 BGR, K, width, height",
    "registration": "H_ground (T, 3, 3) ground -> pixels of every frame",
    "track": "retained detections (frame, key): the windows",
    "motion_model": "MotionModel.to_artefact()",
    "poses": "initial poses (initializer/*)",
    "background": "frames (T, H, W, 3) + enabled (background/*; none: no background model)",
    "appearance": "hist (P, b, b, b), space, background_hist",
}
OUTPUTS = {"poses": "refined poses (the initializer's fields) plus trace (E,), n_evals and image_support (T,) "
                   "(fraction of the body's pixels that differ from the background; NaN without one)"}


#: α further than this many sqrt(eigenvalue) from its prior counts as on the model's plausible bound
ALPHA_BOUND = 3.0


def refinement_diagnostics(ctx: Context, res, windows, model, init_alpha_of, method: str,
                           maxfev: int | None, min_improvement: float) -> dict:
    """Aggregate the windows' outcomes into at most one diagnostic per kind (one per stage run).

    Parameters
    ----------
    ctx : Context
    res : TrackRefinement
    windows : list of (t_a, t_b)
    model : MotionModel
    init_alpha_of : callable
        ``k -> α prior (m,)`` of window k.
    method : str
    maxfev : int or None
        Nelder-Mead's evaluation cap (None for the particle refiner, whose budget is fixed).
    min_improvement : float

    Returns
    -------
    dict
        Per-window summary arrays: ``improvement`` (relative), ``at_cap``, ``still_improving``,
        ``on_bound`` (bool), for the artefact.
    """
    n = len(res.results)
    rel = np.zeros(n)
    at_cap = np.zeros(n, bool)
    still = np.zeros(n, bool)
    bound = np.zeros(n, bool)
    failed = np.zeros(n, bool)
    sd = np.sqrt(np.maximum(np.asarray(model.eigenvalues, float), 1e-12))
    for k, r in enumerate(res.results):
        tr = np.asarray(r.trace, float)
        f0 = float(tr[0]) if len(tr) else np.nan
        rel[k] = (f0 - r.fun) / max(abs(f0), 1.0) if np.isfinite(f0) and np.isfinite(r.fun) else 0.0
        failed[k] = not np.isfinite(r.fun)
        if maxfev is not None and r.n_evals >= maxfev and len(tr) >= 8:
            at_cap[k] = True
            best = np.minimum.accumulate(np.where(np.isfinite(tr), tr, np.inf))
            gain_total = best[0] - best[-1]
            gain_last = best[int(0.75 * len(best))] - best[-1]
            # still improving: the last quarter of the budget brought > 10 % of the window's gain
            still[k] = gain_total > 0 and gain_last > 0.1 * gain_total
        mo_alpha = res.alpha[windows[k][0]]
        bound[k] = bool(np.any(np.abs(mo_alpha - init_alpha_of(k)) > ALPHA_BOUND * sd))
    def ws(mask):
        return [f"{windows[k][0]}..{windows[k][1]}" for k in np.flatnonzero(mask)]
    if failed.any():
        ctx.warn("refine_failed", f"{int(failed.sum())} of {n} windows: no finite objective value; the "
                 "initial motion is kept there", windows=ws(failed))
    near = (rel < min_improvement) & ~failed
    if near.any():
        ctx.warn("refine_near_start", f"{int(near.sum())} of {n} windows improved the objective by less than "
                 f"{100 * min_improvement:g} % of its start value: the refinement stayed at the "
                 "initialisation (weak image evidence, or already at a minimum)", windows=ws(near),
                 improvement=[float(v) for v in rel[near]])
    if still.any():
        ctx.warn("refine_budget_exhausted", f"{int(still.sum())} of {n} windows stopped at the {method} "
                 f"evaluation cap ({maxfev}) while still improving (the last quarter of the evaluations "
                 "brought > 10 % of the gain): raise maxfev", windows=ws(still))
    if bound.any():
        ctx.warn("refine_on_bound", f"{int(bound.sum())} of {n} windows ended with α more than "
                 f"{ALPHA_BOUND:g} sqrt(eigenvalue) from its prior (outside the motion model's plausible "
                 "range)", windows=ws(bound))
    if at_cap.any() and not still.any():
        ctx.log.info("%d of %d windows stopped at the evaluation cap, with the objective flat over the "
                     "last quarter of the budget (no diagnostic)", int(at_cap.sum()), n)
    return {"improvement": rel, "at_cap": at_cap, "still_improving": still, "on_bound": bound}


class RefinerBase(Stage):
    """Shared run(); subclasses set kind/name/method and a Params that subclasses
    ``keypose_flow.refine`` `RefineSettings`, `DiagnosticSettings` and the method's options."""

    inputs = INPUTS
    outputs = OUTPUTS
    method = ""

    def run(self, inputs, params, ctx: Context):
        scene, init_poses = inputs["scene"], inputs["poses"]
        from keypose_flow.motion_model import MotionModel  # lazy: the core module is optional at discovery
        model = MotionModel.from_artefact(inputs["motion_model"])
        frames = np.asarray(scene["frames"])
        T, H, W = frames.shape[:3]
        if len(init_poses["phase"]) != T:
            raise ValueError(f"{self.plugin_id()}: the initial poses cover {len(init_poses['phase'])} "
                             f"frames, the scene {T}; connect the initializer run on this scene")
        bg = inputs["background"]
        backgrounds = np.asarray(bg["frames"]) if bool(bg.get("enabled", True)) else None
        app = inputs["appearance"]
        cams = cameras_from_registration(scene["K"], inputs["registration"]["H_ground"], W, H)
        tr = inputs["track"]
        det = np.asarray(tr["frame"], int)
        order = np.argsort(det)
        key_ph = np.asarray(model.key_phases, float)[np.asarray(tr["key"], int)]
        windows = track_windows(det[order], key_ph[order], bool(model.periodic))
        ends = end_windows(det, np.asarray(init_poses["valid"], bool)) if model.periodic else None
        if not windows:
            ctx.warn("no_window", "fewer than two retained detections: nothing to refine, the initial "
                     "poses are returned", n_detections=int(len(det)))
        phase = np.asarray(init_poses["phase"], float)
        alpha = np.asarray(init_poses["alpha"], float)
        heading = np.unwrap(np.asarray(init_poses["heading"], float))
        init = InitialMotion(phase=phase, alpha=alpha, heading=heading,
                             root_xy=reference_root_xy(model, phase, alpha, init_poses["root_pos"], heading),
                             valid=np.asarray(init_poses["valid"], bool), window=np.full(T, -1))
        t0 = time.perf_counter()
        res = refine_track(model, standard_body(), init, windows, cams, frames, app["hist"],
                           str(app["space"]), backgrounds, app["background_hist"], params, params,
                           progress=ctx.progress, fps=float(scene["fps"]) if "fps" in scene else None,
                           ends=ends)
        windows = res.windows                  # the end windows (extrapolated motion) come last
        summary = refinement_diagnostics(
            ctx, res, windows, model, lambda k: init.alpha[windows[k][0]], self.method,
            params.maxfev if self.method == "nelder_mead" else None, params.min_improvement)
        ctx.log.info("%s: %d windows, %d evaluations, %.1f s; relative improvement per window %s; foot "
                     "term start -> end %s", self.plugin_id(), len(windows), res.n_evals,
                     time.perf_counter() - t0, np.round(summary["improvement"], 3).tolist(),
                     [(round(a["feet"], 1), round(b["feet"], 1))
                      for a, b in zip(res.terms_start, res.terms_end)])
        poses = poses_artefact(model, res.phase, res.alpha, res.root_xy, res.heading, init.valid)
        poses["trace"] = res.trace
        poses["n_evals"] = int(res.n_evals)
        poses["image_support"] = image_support_diagnostics(ctx, poses, frames, backgrounds, cams, params)

        return {"poses": poses}


def image_support_diagnostics(ctx: Context, poses: dict, frames: np.ndarray, backgrounds, cams, params
                              ) -> np.ndarray:
    """Foreground support (T,) of the refined body; warns ``weak_image_support`` for runs of frames
    where the body covers mostly background (keypose_flow.refine.visibility). NaN without a background."""
    T, H, W = frames.shape[:3]
    if backgrounds is None or len(backgrounds) != T:
        return np.full(T, np.nan)
    valid = np.asarray(poses["valid"], bool)
    masks = person_masks(poses["joints"], valid, standard_body(), cams, (H, W), radius_scale=1.0, margin_px=0)
    support = foreground_support(frames, backgrounds, masks, params.support_threshold, ring=(4, 14))
    runs, med = low_support_runs(support, params.support_ratio, params.support_min_frames)
    if runs:
        where = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs)
        low = np.nanmean(np.concatenate([support[a:b + 1] for a, b in runs]))
        ctx.warn("weak_image_support",
                 f"in frames {where} the recovered body stands out from the background by {100 * low:.0f}% "
                 f"(median over the video {100 * med:.0f}%): the person is occluded or out of view there, or the "
                 "poses do not sit on the person; poses in those frames rest on the motion model alone",
                 frames=[[int(a), int(b)] for a, b in runs], support=round(float(low), 3),
                 median_support=round(med, 3))
    return support
