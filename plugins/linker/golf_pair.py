"""``linker/golf_pair``: the best ordered address -> (top) -> finish of each swing."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from keypose_flow.artefacts import Scene, Track
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.linking import GolfParams, golf_trajectory, link_golf
from keypose_flow.linking.stillness import box_motion

from .ports import INPUTS, TRACK_DOC, finish, prepare


class GolfPairLinker(Stage):
    """Golf: one chain of address, top, finish per swing; the root stays put and turns."""

    kind, name, version = "linker", "golf_pair", "4"
    Params = GolfParams
    inputs = INPUTS
    optional_inputs = frozenset({"motion_model"})
    outputs = {"track": Port(Track, TRACK_DOC + "; motion (T,): the golfer's frame-difference motion (static "
                                           "camera, hold_weight > 0)")}

    def run(self, inputs, params: GolfParams, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/golf_pair")
        gp = params
        if params.key_phases is None and inputs.get("motion_model") is not None and params.timing_sigma > 0:
            model = self.input_view(inputs, "motion_model")
            names = [str(k) for k in model.key_names]
            lacking = [k for k in params.order if k not in names]
            if lacking:
                raise ValueError(f"{self.plugin_id()}: the motion model's key postures {names} lack "
                                 f"{lacking}; set 'order' to golf keys or connect the golf motion model")
            gp = replace(params, key_phases=[float(model.key_phases[names.index(k)]) for k in params.order])
        elif params.key_phases is None and params.timing_sigma > 0:
            ctx.warn("no_timing", "no motion_model connected: the keys are linked without the timing term "
                     "(connect motion_model for the keys' phases)")
        motion = self._motion(self.input_view(inputs, "scene"), hyp, params, ctx)
        track = link_golf(hyp, xy, hd, fps, [str(k) for k in np.asarray(hyp["key_names"]).tolist()], gp,
                          motion=motion)
        if not track.success:
            ctx.warn("no_swing", "no ordered address -> finish pair was found; check the detector's golf "
                     "hypotheses or widen min_gap/max_gap/max_distance")
        out = finish(track.to_artefact(golf_trajectory(track)), hyp)
        if motion is not None:
            out["motion"] = motion
        return {"track": out}

    @staticmethod
    def _motion(scene: Scene, hyp: dict, params: GolfParams, ctx: Context):
        """The golfer's frame-difference motion (T,), or None (moving camera, no frames, holds off)."""
        if params.hold_weight <= 0 or len(hyp["frame"]) == 0:
            return None
        if not scene.static_camera or scene.n_frames == 0:
            ctx.log.info("no still holds: the camera moves (or the scene has no frames)")
            return None
        u, v, h = (float(np.median(hyp[k])) for k in ("u", "v", "height_px"))
        return box_motion(scene.frames, (u - 0.6 * h, v - 1.2 * h, u + 0.6 * h, v + 0.1 * h))
