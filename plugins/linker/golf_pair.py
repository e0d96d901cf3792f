"""``linker/golf_pair``: the best ordered address -> (top) -> finish of each swing."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Scene, Track
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.linking import GolfParams, golf_trajectory, link_golf
from keypose_flow.linking.stillness import box_motion
from keypose_flow.motion_model import MotionModel

from .ports import INPUTS, TRACK_DOC, finish, prepare


@dataclass
class Params:
    order: list = param(factory=lambda: ["address", "top", "finish"],
                        doc="key names of a swing in order; first and last required")
    min_gap: float = param(0.2, "shortest time between consecutive keys, s")
    max_gap: float = param(4.0, "longest time between consecutive keys, s")
    max_distance: float = param(0.5, "ground distance allowed between a swing's keys, m")
    max_heading_change_deg: float = param(50.0, "change of the model frame heading allowed between keys "
                                          "(the hips turn ~140° from top to finish; the frame does not), degrees")
    skip_penalty: float = param(1.0, "log penalty for a missing middle key")
    reward: float = param(1.0, "log reward per key")
    score_weight: float = param(5.0, "weight of log(b / median b): a chain of strong detections beats a "
                                "longer chain of clutter")
    max_swings: int = param(1, "swings to extract")
    min_swing_score: float = param(0.0, "objective a further swing must exceed")
    timing_sigma: float = param(0.3, "σ of log(gap / expected gap) for the keys' phases in the motion model "
                                "at the best swing duration (needs the motion_model input; 0: off)")
    tempo_min: float = param(0.5, "shortest swing duration searched, seconds per unit of phase")
    tempo_max: float = param(16.0, "longest swing duration searched (slow-motion clips), s")
    hold_ratio: float = param(0.85, "a held key (address: its last frame, finish: its first) moves to the "
                              "next hypothesis at the same place scoring this fraction of the hold's best "
                              "(0: off)")
    hold_gap: float = param(0.3, "longest time between two hypotheses of one hold, s")
    hold_weight: float = param(1.0, "static camera: an address / finish inside a still run of the golfer's "
                               "box (frame differences) gains hold_weight · log(1 + seconds / hold_scale) "
                               "and takes the run's last / first frame (0: scores alone, as in version 3)")
    hold_scale: float = param(0.5, "seconds of still hold worth log 2 of evidence")
    still_fraction: float = param(0.25, "a frame is still below m5 + still_fraction · (m90 − m5) of the "
                                  "video's motion percentiles")
    min_hold: float = param(0.25, "shortest still run, s")


class GolfPairLinker(Stage):
    """Golf: one chain of address, top, finish per swing; the root stays put and turns."""

    kind, name, version = "linker", "golf_pair", "4"
    Params = Params
    inputs = INPUTS
    optional_inputs = frozenset({"motion_model"})
    outputs = {"track": Port(Track, TRACK_DOC + "; motion (T,): the golfer's frame-difference motion (static "
                                           "camera, hold_weight > 0)")}

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/golf_pair")
        key_phases = None
        if inputs.get("motion_model") is not None and params.timing_sigma > 0:
            model = self.input_view(inputs, "motion_model")
            names = [str(k) for k in model.key_names]
            lacking = [k for k in params.order if k not in names]
            if lacking:
                raise ValueError(f"{self.plugin_id()}: the motion model's key postures {names} lack "
                                 f"{lacking}; set 'order' to golf keys or connect the golf motion model")
            key_phases = [float(model.key_phases[names.index(k)]) for k in params.order]
        elif params.timing_sigma > 0:
            ctx.warn("no_timing", "no motion_model connected: the keys are linked without the timing term "
                     "(connect motion_model for the keys' phases)")
        gp = GolfParams(order=list(params.order), min_gap=params.min_gap, max_gap=params.max_gap,
                        max_distance=params.max_distance,
                        max_heading_change=float(np.deg2rad(params.max_heading_change_deg)),
                        skip_penalty=params.skip_penalty, reward=params.reward,
                        score_weight=params.score_weight, max_swings=params.max_swings,
                        min_swing_score=params.min_swing_score, key_phases=key_phases,
                        timing_sigma=params.timing_sigma, tempo_range=(params.tempo_min, params.tempo_max),
                        hold_ratio=params.hold_ratio, hold_gap=params.hold_gap,
                        hold_weight=params.hold_weight, hold_scale=params.hold_scale,
                        still_fraction=params.still_fraction, min_hold=params.min_hold)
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
    def _motion(scene: Scene, hyp: dict, params: Params, ctx: Context):
        """The golfer's frame-difference motion (T,), or None (moving camera, no frames, holds off)."""
        if params.hold_weight <= 0 or len(hyp["frame"]) == 0:
            return None
        if not scene.static_camera or scene.n_frames == 0:
            ctx.log.info("no still holds: the camera moves (or the scene has no frames)")
            return None
        u, v, h = (float(np.median(hyp[k])) for k in ("u", "v", "height_px"))
        return box_motion(scene.frames, (u - 0.6 * h, v - 1.2 * h, u + 0.6 * h, v + 0.1 * h))
