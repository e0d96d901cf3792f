"""What the two refiner stages share: ports, parameters, and the run over a track's windows."""
from __future__ import annotations

import time

import numpy as np

from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Stage, param

from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.initialize import InitialMotion
from keypose_flow.refine.poses import poses_artefact, reference_root_xy
from keypose_flow.refine.windows import RefineSettings, refine_track, track_windows

INPUTS = {
    "scene": "frames (T, H, W, 3) uint8 BGR, K, width, height",
    "registration": "H_ground (T, 3, 3) ground -> pixels of every frame",
    "track": "retained detections (frame, key): the windows",
    "motion_model": "MotionModel.to_artefact()",
    "poses": "initial poses (initializer/*)",
    "background": "frames (T, H, W, 3) + enabled (background/*; none: no background model)",
    "appearance": "hist (P, b, b, b), space, background_hist",
}
OUTPUTS = {"poses": "refined poses (the initializer's fields) plus trace (E,) and n_evals"}


def common_params():
    """Fields shared by both refiners' Params (name -> param)."""
    return dict(
        lam=param(10.0, "λ of Eq. 16: weight of the squared facing-vs-moving angle, per frame per rad^2"),
        prior_weight=param(1.0, "weight of the α prior of Eq. 7"),
        state_weight=param(-1.0, "weight of the root states' pull towards the detections; -1: 0 for walking, "
                                 "1 for golf (a static single view leaves depth and turn to the detections)"),
        stride=param(2, "keep one pixel in stride x stride in the likelihood (labels rendered at 1/stride)"),
        sigma=param(12.0, "background Gaussian standard deviation, levels (<= 0: estimated robustly from the window)"),
        outlier=param(0.05, "weight of the uniform outlier density in the background model"),
        seed=param(0, "seed of the stage's random generator"),
    )


class RefinerBase(Stage):
    """Shared run(); subclasses set kind/name/Params and ``method_options(params)``."""

    inputs = INPUTS
    outputs = OUTPUTS
    method = ""

    def method_options(self, params) -> dict:
        raise NotImplementedError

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
        if not windows:
            ctx.warn("no_window", "fewer than two retained detections: nothing to refine, the initial "
                     "poses are returned", n_detections=int(len(det)))
        phase = np.asarray(init_poses["phase"], float)
        alpha = np.asarray(init_poses["alpha"], float)
        heading = np.unwrap(np.asarray(init_poses["heading"], float))
        init = InitialMotion(phase=phase, alpha=alpha, heading=heading,
                             root_xy=reference_root_xy(model, phase, alpha, init_poses["root_pos"], heading),
                             valid=np.asarray(init_poses["valid"], bool), window=np.full(T, -1))
        settings = RefineSettings(method=self.method, lam=params.lam, prior_weight=params.prior_weight,
                                  state_weight=params.state_weight,
                                  stride=params.stride, sigma=params.sigma, outlier=params.outlier,
                                  seed=params.seed, options=self.method_options(params))
        t0 = time.perf_counter()
        res = refine_track(model, standard_body(), init, windows, cams, frames, app["hist"],
                           str(app["space"]), backgrounds, app["background_hist"], settings,
                           progress=ctx.progress)
        failed = [k for k, r in enumerate(res.results) if not r.success]
        if failed:
            ctx.warn("refine_not_converged", f"{len(failed)} of {len(res.results)} windows did not "
                     "converge; their best point is kept", windows=failed)
        ctx.log.info("%s: %d windows, %d evaluations, %.1f s", self.plugin_id(), len(windows),
                     res.n_evals, time.perf_counter() - t0)
        poses = poses_artefact(model, res.phase, res.alpha, res.root_xy, res.heading, init.valid)
        poses["trace"] = res.trace
        poses["n_evals"] = int(res.n_evals)
        return {"poses": poses}
