"""``appearance/part_histograms``: a colour histogram per body part from the frames of the detections."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Scene, Track
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.refine.appearance import SPACES, part_histograms, quantise
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.labels import label_frames


@dataclass
class Params:
    bins: int = param(8, "histogram bins per colour channel")
    space: str = param("hsv", "colour space of the histograms", choices=SPACES)
    smooth: float = param(0.7, "Gaussian smoothing over the bins (sigma, bins)")
    floor: float = param(0.02, "mass of the uniform distribution mixed in (no colour has zero probability)")
    shrink: float = param(0.8, "part radii multiplier when labelling pixels (keeps edges out)")
    around: int = param(1, "also use frames up to this far from each detection")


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
        frames = scene.frames
        T, H, W = frames.shape[:3]
        det = np.unique(self.input_view(inputs, "track").frame)
        use = np.unique(np.clip((det[:, None] + np.arange(-params.around, params.around + 1)).ravel(),
                                0, T - 1))
        use = use[poses.valid[use]]
        if len(use) == 0:
            raise ValueError("appearance/part_histograms: no detection frame has a valid initial pose; "
                             "connect the initializer's poses for this track")
        body = standard_body()
        cams = cameras_from_registration(scene.K, self.input_view(inputs, "registration").H_ground[use], W, H)
        joints = poses.joints[use]
        labels = label_frames(joints, body, cams, (H, W), params.shrink)
        # pixels near the body are neither part nor background (label 255 is ignored)
        near = label_frames(joints, body, cams, (H, W), 1.0 / params.shrink) > 0
        labels[(labels == 0) & near] = 255
        q = quantise(frames[use], params.bins, params.space)
        hist, bh = part_histograms(q, labels, body.n_parts, params.bins, params.space,
                                   params.smooth, params.floor)
        return {"appearance": {"hist": hist, "bins": int(params.bins), "space": params.space,
                               "background_hist": bh, "part_names": np.array(body.part_names),
                               "frames": use}}
