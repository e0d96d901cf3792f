"""``registration/homography_chain``: keyframe-anchored chain of ground-plane homographies.

Interest points (ORB by default; docs/link.md compares ORB, SIFT, Shi-Tomasi and AKAZE), guided
Lucas-Kanade tracking against recent keyframes and the previous frame, RANSAC, both ways from the
reference frame. Person boxes come from the optional ``hypotheses`` input (the strongest per frame) and
from the person track ``source/video`` left in the scene. The chain runs on the original video's frames
(``resolution: original``), not on the frames ``source/video`` resized to fit the person, and hands its
homographies out in the scene's pixels (:mod:`keypose_flow.registration.resolution`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Hypotheses, Registration, Scene
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.registration import ChainParams
from keypose_flow.registration.resolution import register_scene, scene_person_boxes


@dataclass
class Params(ChainParams):
    boxes_per_frame: int = param(1, "strongest hypotheses per frame kept out of keyframes as person boxes")
    mask_person_track: bool = param(True, "also keep the scene's person track box (source/video) out of keyframes")
    resolution: str = param("original", "frames registered: the original video's (read again from the scene's "
                                        "video_path when source/video resized it) or the scene's own",
                            choices=("original", "scene"))
    max_side_px: float = param(480.0, "working frames' longest side, pixels (larger originals are shrunk; "
                                      "0: no limit). 480 since 2026-12-18e (320 before): the chain's pixel "
                                      "constants (RANSAC 1 px, forward-backward 0.5 px, the parallax test's "
                                      "2 px) are working pixels, and at 320 a 480x360 hand-held scene's "
                                      "crate faces moved with the ground to within them long enough to drag "
                                      "the fit (stress w12: 0.42 -> 0.16 m at the walker; every other "
                                      "scene within 2 mm or better)", low=0)


class HomographyChain(Stage):
    """Per-frame ground -> image homographies of a moving camera."""

    kind, name, version = "registration", "homography_chain", "3"
    Params = Params
    inputs = {"scene": Port(Scene, "frames, K, ref_frame, H_ground_ref; scale, video_path, persons (source/video)"),
              "hypotheses": Port(Hypotheses, "optional: detector hypotheses, whose boxes are masked")}
    optional_inputs = frozenset({"hypotheses"})
    outputs = {"registration": Port(Registration, "H_ground (T, 3, 3), H_pair (T, 3, 3), inliers (T,), valid (T,), "
                                                  "static, pair_inliers, pair_valid, keyframes")}

    def run(self, inputs, params: Params, ctx: Context):
        self.input_view(inputs, "scene")                 # validated; the extras are read from the dict
        scene = inputs["scene"]
        hyp = self.input_view(inputs, "hypotheses")
        boxes = scene_person_boxes(scene, None if hyp is None else hyp.to_artefact(), params.boxes_per_frame,
                                   track=params.mask_person_track)
        res, wf = register_scene(scene, boxes, params, max_side_px=params.max_side_px,
                                 resolution=params.resolution)
        s = float(scene.get("scale", 1.0) or 1.0)
        if params.resolution == "original" and wf.source == "scene" and abs(s - 1.0) > 1e-9:
            ctx.warn("registration_resized", f"registered on the resized frames: {wf.message}", scale=s)
        if not res.success:
            bad = np.flatnonzero(~res.valid)
            ctx.warn("chain_inliers_low", f"{len(bad)} frames had fewer than {params.min_inliers} ground "
                     "inliers and were bridged by interpolation; check the registration overlay or lower "
                     "min_inliers", frames=bad.tolist()[:50])
        ctx.log.info("%s (%s)", res.message, wf.message)
        return {"registration": res.to_artefact()}
