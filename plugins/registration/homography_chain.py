"""``registration/homography_chain``: keyframe-anchored chain of ground-plane homographies.

Interest points (ORB by default; docs/link.md compares ORB, SIFT, Shi-Tomasi and AKAZE), guided
Lucas-Kanade tracking against recent keyframes and the previous frame, RANSAC, both ways from the
reference frame. Person boxes come from the optional ``hypotheses`` input (the strongest per frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Hypotheses, Registration, Scene
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.registration import ChainParams, boxes_from_hypotheses, register_sequence


@dataclass
class Params(ChainParams):
    boxes_per_frame: int = param(1, "strongest hypotheses per frame kept out of keyframes as person boxes")


class HomographyChain(Stage):
    """Per-frame ground -> image homographies of a moving camera."""

    kind, name, version = "registration", "homography_chain", "2"
    Params = Params
    inputs = {"scene": Port(Scene, "frames, K, ref_frame, H_ground_ref"),
              "hypotheses": Port(Hypotheses, "optional: detector hypotheses, whose boxes are masked")}
    optional_inputs = frozenset({"hypotheses"})
    outputs = {"registration": Port(Registration, "H_ground (T, 3, 3), H_pair (T, 3, 3), inliers (T,), valid (T,), "
                                                  "static, pair_inliers, pair_valid, keyframes")}

    def run(self, inputs, params: Params, ctx: Context):
        scene = self.input_view(inputs, "scene")
        hyp = self.input_view(inputs, "hypotheses")
        boxes = None if hyp is None else boxes_from_hypotheses(hyp.to_artefact(), scene.n_frames,
                                                               params.boxes_per_frame)
        res = register_sequence(scene.frames, scene.K, scene.H_ground_ref, scene.ref_frame, boxes=boxes,
                                params=params)
        if not res.success:
            bad = np.flatnonzero(~res.valid)
            ctx.warn("chain_inliers_low", f"{len(bad)} frames had fewer than {params.min_inliers} ground "
                     "inliers and were bridged by interpolation; check the registration overlay or lower "
                     "min_inliers", frames=bad.tolist()[:50])
        ctx.log.info("%s", res.message)
        return {"registration": res.to_artefact()}
