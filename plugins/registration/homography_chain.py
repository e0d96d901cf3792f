"""``registration/homography_chain``: keyframe-anchored chain of ground-plane homographies.

Interest points (ORB by default; docs/link.md compares ORB, SIFT, Shi-Tomasi and AKAZE), guided
Lucas-Kanade tracking against recent keyframes and the previous frame, RANSAC, both ways from the
reference frame. Person boxes come from the optional ``hypotheses`` input (the strongest per frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.registration import ChainParams, boxes_from_hypotheses, register_sequence


@dataclass
class Params(ChainParams):
    boxes_per_frame: int = param(1, "strongest hypotheses per frame kept out of keyframes as person boxes")


class HomographyChain(Stage):
    """Per-frame ground -> image homographies of a moving camera."""

    kind, name, version = "registration", "homography_chain", "2"
    Params = Params
    inputs = {"scene": "frames, K, ref_frame, H_ground_ref",
              "hypotheses": "optional: detector hypotheses, whose boxes are masked"}
    optional_inputs = frozenset({"hypotheses"})
    outputs = {"registration": "H_ground (T, 3, 3), H_pair (T, 3, 3), inliers (T,), valid (T,), static, "
                               "pair_inliers, pair_valid, keyframes"}

    def run(self, inputs, params: Params, ctx: Context):
        scene = inputs["scene"]
        frames = scene["frames"]
        T = int(np.asarray(frames).shape[0])
        boxes = None
        if "hypotheses" in inputs and inputs["hypotheses"] is not None:
            boxes = boxes_from_hypotheses(inputs["hypotheses"], T, params.boxes_per_frame)
        res = register_sequence(frames, scene["K"], scene["H_ground_ref"], int(scene.get("ref_frame", 0)),
                                boxes=boxes, params=params)
        if not res.success:
            bad = np.flatnonzero(~res.valid)
            ctx.warn("chain_inliers_low", f"{len(bad)} frames had fewer than {params.min_inliers} ground "
                     "inliers and were bridged by interpolation; check the registration overlay or lower "
                     "min_inliers", frames=bad.tolist()[:50])
        ctx.log.info("%s", res.message)
        return {"registration": res.to_artefact()}
