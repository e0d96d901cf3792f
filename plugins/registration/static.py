"""``registration/static``: one ground homography (the reference frame's) for every frame."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.registration import static_registration


@dataclass
class Params:
    strict: bool = param(False, "raise instead of warning when the scene says the camera moves")


class StaticRegistration(Stage):
    """Static camera: ``H_ground[t] = H_ground_ref``, ``H_pair[t] = I``."""

    kind, name, version = "registration", "static", "1"
    Params = Params
    inputs = {"scene": "frames, H_ground_ref, static_camera"}
    outputs = {"registration": "H_ground (T, 3, 3), H_pair (T, 3, 3), inliers (T,), valid (T,), static"}

    def run(self, inputs, params: Params, ctx: Context):
        scene = inputs["scene"]
        T = int(np.asarray(scene["frames"]).shape[0])
        if not bool(scene.get("static_camera", True)):
            msg = (f"scene {scene.get('name', '')!r} has a moving camera; registration/static gives every "
                   "frame the reference homography (use registration/homography_chain)")
            if params.strict:
                raise ValueError("registration/static: " + msg)
            ctx.warn("moving_camera", msg)
        return {"registration": static_registration(T, scene["H_ground_ref"]).to_artefact()}
