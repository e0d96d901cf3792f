"""``background/static_median``: the per-pixel median of the frames of a static camera."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.refine.background import static_backgrounds
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.labels import person_masks


@dataclass
class Params:
    max_frames: int = param(101, "at most this many regularly spaced frames enter the median")
    gain: bool = param(True, "rescale the median to every frame's exposure (per-channel median ratio)")
    mask_scale: float = param(1.5, "with poses connected: radii multiplier of the person mask")
    mask_margin: int = param(6, "with poses connected: dilation of the person mask, pixels")


class StaticMedianBackground(Stage):
    """Background of a static camera: the per-pixel median image, rescaled to each frame's exposure."""

    kind, name, version = "background", "static_median", "1"
    Params = Params
    inputs = {"scene": "scene bundle: frames (T, H, W, 3) uint8 BGR, static_camera",
              "poses": "optional initial poses: the person's pixels are left out of the median",
              "registration": "optional (with poses): H_ground for the person mask"}
    optional_inputs = frozenset({"poses", "registration"})
    outputs = {"background": "frames (T, H, W, 3) uint8 BGR (the median image, gain-matched to each frame), enabled"}

    def run(self, inputs, params, ctx: Context):
        scene = inputs["scene"]
        frames = np.asarray(scene["frames"])
        if not bool(scene.get("static_camera", True)):
            ctx.warn("moving_camera", "the scene's camera moves; a static median blurs the background "
                     "— use background/homography_mosaic", n_frames=len(frames))
        masks = None
        if "poses" in inputs and "registration" in inputs:
            T, H, W = frames.shape[:3]
            cams = cameras_from_registration(scene["K"], inputs["registration"]["H_ground"], W, H)
            masks = person_masks(inputs["poses"]["joints"], inputs["poses"]["valid"], standard_body(), cams,
                                 (H, W), params.mask_scale, params.mask_margin)
        bg = static_backgrounds(frames, max_frames=params.max_frames, gain=params.gain, person_masks=masks)
        return {"background": {"frames": bg, "enabled": True}}
