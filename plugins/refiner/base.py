"""The refiner stages' shared ports and run: the track's windows refined by :mod:`keypose_flow.refine`,
and its findings (:mod:`keypose_flow.refine.diagnostics`) raised as diagnostics."""
from __future__ import annotations

import time

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Scene, Track
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.motion_model import MotionModel

from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.initialize import InitialMotion, frame_kinds, whole_clip_windows
from keypose_flow.refine.diagnostics import image_support, window_outcomes
from keypose_flow.refine.poses import poses_artefact, reference_root_xy
from keypose_flow.refine.windows import TrackData, end_windows, refine_track, track_windows

INPUTS = {
    "scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR, K, fps"),
    "registration": Port(Registration, "H_ground (T, 3, 3) ground -> pixels of every frame"),
    "track": Port(Track, "retained detections (frame, key): the windows"),
    "motion_model": Port(MotionModel, "MotionModel.to_artefact()"),
    "poses": Port(Poses, "initial poses (initializer/*)"),
    "background": "frames (T, H, W, 3) + enabled (background/*; none: no background model)",
    "appearance": "hist (P, b, b, b), space, background_hist",
}
OUTPUTS = {"poses": Port(Poses, "refined poses (the initializer's fields) plus trace (E,), n_evals and "
                                "image_support (T,) (fraction of the body's pixels that differ from the "
                                "background; NaN without one)")}


class RefinerBase(Stage):
    """Shared run(); subclasses set kind/name/version and a Params that subclasses
    ``keypose_flow.refine`` `RefineSettings`, `DiagnosticSettings` and the method's options."""

    inputs = INPUTS
    outputs = OUTPUTS

    def run(self, inputs, params, ctx: Context):
        scene, init_poses = self.input_view(inputs, "scene"), self.input_view(inputs, "poses")
        model = self.input_view(inputs, "motion_model")
        frames = scene.frames
        T, H, W = frames.shape[:3]
        if init_poses.n_frames != T:
            raise ValueError(f"{self.plugin_id()}: the initial poses cover {init_poses.n_frames} "
                             f"frames, the scene {T}; connect the initializer run on this scene")
        bg = inputs["background"]
        backgrounds = np.asarray(bg["frames"]) if bool(bg.get("enabled", True)) else None
        app = inputs["appearance"]
        cams = cameras_from_registration(scene.K, self.input_view(inputs, "registration").H_ground, W, H)
        tr = self.input_view(inputs, "track")
        det = tr.frame
        order = np.argsort(det)
        key_ph = np.asarray(model.key_phases, float)[tr.key]
        windows = track_windows(det[order], key_ph[order], bool(model.periodic))
        ends = end_windows(det, init_poses.valid) if model.periodic else None
        if not model.periodic:             # golf: the stand and the follow-through join their swing's window
            windows = whole_clip_windows(windows, init_poses.valid)
        if not windows:
            ctx.warn("no_window", "fewer than two retained detections: nothing to refine, the initial "
                     "poses are returned", n_detections=int(len(det)))
        phase, alpha = init_poses.phase, init_poses.alpha
        heading = np.unwrap(init_poses.heading)
        init = InitialMotion(phase=phase, alpha=alpha, heading=heading,
                             root_xy=reference_root_xy(model, phase, alpha, init_poses.root_pos, heading,
                                                       init_poses.body_scale),
                             valid=init_poses.valid, window=np.full(T, -1))
        t0 = time.perf_counter()
        data = TrackData(model=model, body=standard_body(), cameras=cams, frames=frames, hist=app["hist"],
                         space=str(app["space"]), backgrounds=backgrounds, background_hist=app["background_hist"],
                         fps=float(scene.fps), body_scale=init_poses.body_scale)
        res = refine_track(data, init, windows, params, params, progress=ctx.progress, ends=ends)
        windows = res.windows                  # the end windows (extrapolated motion) come last
        outcomes = window_outcomes(res.results, windows, res.alpha, init.alpha, model.eigenvalues,
                                   params.min_improvement)
        for f in outcomes.findings():
            ctx.warn(f.code, f.message, **f.details)
        if outcomes.at_cap.any() and not outcomes.still_improving.any():
            ctx.log.info("%d of %d windows stopped at the evaluation cap, with the objective flat over the "
                         "last quarter of the budget (no diagnostic)", int(outcomes.at_cap.sum()), len(windows))
        ctx.log.info("%s: %d windows, %d evaluations, %.1f s; relative improvement per window %s; foot "
                     "term start -> end %s", self.plugin_id(), len(windows), res.n_evals,
                     time.perf_counter() - t0, np.round(outcomes.improvement, 3).tolist(),
                     [(round(a["feet"], 1), round(b["feet"], 1))
                      for a, b in zip(res.terms_start, res.terms_end)])
        poses = poses_artefact(model, res.phase, res.alpha, res.root_xy, res.heading, init.valid,
                               body_scale=init_poses.body_scale)
        poses["frame_kind"] = frame_kinds(T, init_poses.frame_kind, windows)
        poses["trace"] = res.trace
        poses["n_evals"] = int(res.n_evals)
        poses["image_support"], findings = image_support(frames, backgrounds, poses["joints"], poses["valid"],
                                                         standard_body(init_poses.body_scale), cams, params)
        for f in findings:
            ctx.warn(f.code, f.message, **f.details)
        return {"poses": poses}
