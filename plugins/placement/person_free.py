"""``placement/person_free_background``: the background model with the region around the person rebuilt
from frames where she stands elsewhere (:mod:`keypose_flow.placement.background`). A walker seen
front-on or from behind stays on the same pixels for seconds and the builders' medians hold her; the
ground contact (``placement/ground_contact``) and the refiner's silhouettes need the ground she stands on."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Scene
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.placement.background import CleanBackgroundSettings, person_free_background
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.labels import MASK_CHUNK, PersonMaskSettings, person_masks


@dataclass
class Params(PersonMaskSettings, CleanBackgroundSettings):
    """:class:`keypose_flow.placement.background.CleanBackgroundSettings` and the person mask's size."""


class PersonFreeBackground(Stage):
    """The background around the person rebuilt from the frames where she stands elsewhere."""

    kind, name, version = "placement", "person_free_background", "1"
    Params = Params
    inputs = {"scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR, K"),
              "registration": Port(Registration, "H_ground (T, 3, 3): the ground plane between frames"),
              "poses": Port(Poses, "initial poses (initializer/*): where the person is in each frame"),
              "background": "frames (T, H, W, 3) + enabled (background/*)"}
    outputs = {"background": "frames (T, H, W, 3) uint8 BGR, enabled, trusted (T, H, W) bool (False: too few "
                             "person-free samples, the given background kept there)"}

    def run(self, inputs, params: Params, ctx: Context):
        bg = inputs["background"]
        if not bool(bg.get("enabled", True)) or not params.clean_background:
            return {"background": dict(bg)}
        scene, poses = self.input_view(inputs, "scene"), self.input_view(inputs, "poses")
        frames = scene.frames
        T, H, W = frames.shape[:3]
        if poses.n_frames != T:
            raise ValueError(f"{self.plugin_id()}: the poses cover {poses.n_frames} frames, the scene {T}; "
                             "connect the initializer run on this scene")
        reg = self.input_view(inputs, "registration")
        cams = cameras_from_registration(scene.K, reg.H_ground, W, H)
        masks = person_masks(poses.joints, poses.valid, standard_body(poses.body_scale), cams, (H, W),
                             params.mask_scale, params.mask_margin, allocate=ctx.allocate)
        # frames, the backgrounds and the outputs stay lazy on a long clip (read and written in blocks)
        out, trusted = person_free_background(frames, bg["frames"], reg.H_ground, masks,
                                              frames_to_clean=poses.valid, settings=params,
                                              allocate=ctx.allocate)
        n_person = n_kept = 0
        for s in range(0, T, MASK_CHUNK):
            m = np.asarray(masks[s:s + MASK_CHUNK], bool)
            n_person += int(m.sum())
            n_kept += int(np.asarray(trusted[s:s + MASK_CHUNK], bool)[m].sum())
        ctx.log.info("%s: %.0f %% of the person's pixels rebuilt person-free", self.plugin_id(),
                     100.0 * n_kept / n_person if n_person else 0.0)
        res = {k: v for k, v in bg.items() if k not in ("frames", "trusted")}
        res.update({"frames": out, "enabled": True, "trusted": trusted})
        return {"background": res}
