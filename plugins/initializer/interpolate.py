"""``initializer/interpolate``: initial per-frame poses between the retained detections (step 6)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param

from keypose_flow.refine.initialize import interpolate_track
from keypose_flow.refine.poses import poses_artefact


@dataclass
class Params:
    max_extra_cycles: int = param(2, "at most this many whole cycles added to a long gap (walking)")


class InterpolateInitializer(Stage):
    """Average α, regular phase, spline root between detections; golf: root fixed, turning about z."""

    kind, name, version = "initializer", "interpolate", "1"
    Params = Params
    inputs = {"track": "retained detections: frame, ground_xy, heading, alpha, key",
              "motion_model": "MotionModel.to_artefact() (key_phases, periodic, skeleton)",
              "registration": "H_ground (T, 3, 3): sets the number of frames T"}
    outputs = {"poses": "phase, alpha, root_pos, heading, rotations, joints, markers, valid (T frames)"}

    def run(self, inputs, params, ctx: Context):
        from keypose_flow.motion_model import MotionModel  # lazy: the core module is optional at discovery
        model = MotionModel.from_artefact(inputs["motion_model"])
        tr = inputs["track"]
        T = len(inputs["registration"]["H_ground"])
        frames = np.asarray(tr["frame"], int)
        if len(frames) < 2:
            ctx.warn("few_detections", f"the track retains {len(frames)} detection(s); poses are held "
                     "constant and only that frame is valid", n_detections=int(len(frames)))
        init = interpolate_track(frames, tr["ground_xy"], tr["heading"], tr["alpha"], tr["key"],
                                 model.key_phases, T, periodic=bool(model.periodic),
                                 max_extra_cycles=params.max_extra_cycles)
        poses = poses_artefact(model, init.phase, init.alpha, init.root_xy, init.heading, init.valid)
        return {"poses": poses}
