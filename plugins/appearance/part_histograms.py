"""``appearance/part_histograms``: a colour histogram per body part from the frames of the detections."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.artefacts import Poses, Registration, Scene, Track
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.refine.appearance import AppearanceSettings, learn_appearance
from keypose_flow.refine.cameras import cameras_from_registration


@dataclass
class Params(AppearanceSettings):
    """The core settings of the histograms (keypose_flow.refine.appearance.AppearanceSettings)."""


class PartHistograms(Stage):
    """Per-part colour histograms learned where the initial poses project at the detection frames."""

    kind, name, version = "appearance", "part_histograms", "1"
    Params = Params
    inputs = {"scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR, K"),
              "registration": Port(Registration, "H_ground (T, 3, 3)"),
              "poses": Port(Poses, "initial poses (joints (T, B, 3), valid)"),
              "track": Port(Track, "retained detections (frame)")}
    outputs = {"appearance": "hist (P, b, b, b), bins, space, background_hist (b, b, b), part_names"}

    def run(self, inputs, params, ctx: Context):
        scene, poses = self.input_view(inputs, "scene"), self.input_view(inputs, "poses")
        H_ground = self.input_view(inputs, "registration").H_ground
        H, W = scene.frames.shape[1:3]
        app = learn_appearance(scene.frames, poses.joints, poses.valid,
                               lambda use: cameras_from_registration(scene.K, H_ground[use], W, H),
                               self.input_view(inputs, "track").frame, standard_body(poses.body_scale), params)
        return {"appearance": app}
