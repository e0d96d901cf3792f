"""``background/static_median``: the per-pixel median of the frames of a static camera."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.artefacts import Poses, Registration, Scene
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.refine.background import StaticMedianSettings, static_backgrounds
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.labels import PersonMaskSettings, person_masks


@dataclass
class Params(PersonMaskSettings, StaticMedianSettings):
    """The person mask and the builder's settings (both core)."""


class StaticMedianBackground(Stage):
    """Background of a static camera: the per-pixel median image, rescaled to each frame's exposure."""

    kind, name, version = "background", "static_median", "1"
    Params = Params
    inputs = {"scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR, static_camera"),
              "poses": Port(Poses, "optional initial poses: the person's pixels are left out of the median"),
              "registration": Port(Registration, "optional (with poses): H_ground for the person mask")}
    optional_inputs = frozenset({"poses", "registration"})
    outputs = {"background": "frames (T, H, W, 3) uint8 BGR (the median image, gain-matched to each frame), enabled"}

    def run(self, inputs, params, ctx: Context):
        scene = self.input_view(inputs, "scene")
        frames = scene.frames
        if not scene.static_camera:
            ctx.warn("moving_camera", "the scene's camera moves; a static median blurs the background "
                     "— use background/homography_mosaic", n_frames=len(frames))
        masks = None
        poses, reg = self.input_view(inputs, "poses"), self.input_view(inputs, "registration")
        if poses is not None and reg is not None:
            T, H, W = frames.shape[:3]
            cams = cameras_from_registration(scene.K, reg.H_ground, W, H)
            masks = person_masks(poses.joints, poses.valid, standard_body(poses.body_scale), cams, (H, W), params.mask_scale,
                                 params.mask_margin)
        bg = static_backgrounds(frames, max_frames=params.max_frames, gain=params.gain, person_masks=masks,
                                out=ctx.allocate(frames.shape, "uint8"))  # a long clip: chunks on disk
        return {"background": {"frames": bg, "enabled": True}}
