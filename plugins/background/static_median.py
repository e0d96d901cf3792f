"""``background/static_median``: the per-pixel median of the frames of a static camera."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.refine.background import static_backgrounds


@dataclass
class Params:
    max_frames: int = param(101, "at most this many regularly spaced frames enter the median")
    gain: bool = param(True, "rescale the median to every frame's exposure (per-channel median ratio)")


class StaticMedianBackground(Stage):
    """Background of a static camera: the per-pixel median image, rescaled to each frame's exposure."""

    kind, name, version = "background", "static_median", "1"
    Params = Params
    inputs = {"scene": "scene bundle: frames (T, H, W, 3) uint8 BGR, static_camera"}
    outputs = {"background": "frames (T, H, W, 3) uint8 BGR (the median image, gain-matched to each frame), enabled"}

    def run(self, inputs, params, ctx: Context):
        scene = inputs["scene"]
        frames = np.asarray(scene["frames"])
        if not bool(scene.get("static_camera", True)):
            ctx.warn("moving_camera", "the scene's camera moves; a static median blurs the background "
                     "— use background/homography_mosaic", n_frames=len(frames))
        bg = static_backgrounds(frames, max_frames=params.max_frames, gain=params.gain)
        return {"background": {"frames": bg, "enabled": True}}
