"""``registration/static``: one ground homography (the reference frame's) for every frame."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.artefacts import Registration, Scene
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.registration import static_registration


@dataclass
class Params:
    strict: bool = param(False, "raise instead of warning when the scene says the camera moves")


class StaticRegistration(Stage):
    """Static camera: ``H_ground[t] = H_ground_ref``, ``H_pair[t] = I``."""

    kind, name, version = "registration", "static", "1"
    Params = Params
    inputs = {"scene": Port(Scene, "frames, H_ground_ref, static_camera")}
    outputs = {"registration": Port(Registration, "H_ground (T, 3, 3), H_pair (T, 3, 3), inliers (T,), valid (T,), "
                                                  "static")}

    def run(self, inputs, params: Params, ctx: Context):
        scene = self.input_view(inputs, "scene")
        if not scene.static_camera:
            msg = (f"scene {scene.name!r} has a moving camera; registration/static gives every "
                   "frame the reference homography (use registration/homography_chain)")
            if params.strict:
                raise ValueError("registration/static: " + msg)
            ctx.warn("moving_camera", msg)
        return {"registration": static_registration(scene.n_frames, scene.H_ground_ref).to_artefact()}
