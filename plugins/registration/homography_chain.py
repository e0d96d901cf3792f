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
class Params:
    detector: str = param("orb", "interest points", choices=("orb", "sift", "gftt", "akaze"))
    matching: str = param("guided", "guided (warp + Lucas-Kanade) or descriptor matching",
                          choices=("guided", "descriptor"))
    n_features: int = param(1000, "interest points per frame")
    ratio: float = param(0.8, "descriptor ratio test")
    ransac_px: float = param(1.0, "RANSAC inlier threshold, pixels")
    min_inliers: int = param(20, "fewer ground inliers: the frame is refused and bridged")
    n_keyframes: int = param(3, "keyframes matched besides the previous frame")
    keyframe_overlap: float = param(0.5, "new keyframe when the newest keeps less than this share of inliers")
    horizon_margin_px: float = param(15.0, "ground features lie this far below the horizon, pixels")
    person_margin: float = param(0.15, "person boxes grown by this fraction")
    boxes_per_frame: int = param(1, "strongest hypotheses per frame kept out of keyframes as person boxes")
    max_prediction_px: float = param(150.0, "matches farther from their prediction are dropped, pixels")
    fb_px: float = param(0.5, "forward-backward tracking tolerance, pixels")
    max_strikes: int = param(2, "keyframe points that were outliers more often are dropped")
    seed: int = param(0, "seed of OpenCV's RANSAC generator")
    verify_height_m: float = param(0.2, "only keyframe points seen to follow the ground over a baseline where "
                                        "a point this high (metres) would move 2*ransac_px carry the fit "
                                        "(0: all points)")
    min_verified: int = param(80, "fewer verified correspondences: all carry the fit")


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
        cp = ChainParams(detector=params.detector, n_features=params.n_features, ratio=params.ratio,
                         ransac_px=params.ransac_px, min_inliers=params.min_inliers,
                         n_keyframes=params.n_keyframes, keyframe_overlap=params.keyframe_overlap,
                         horizon_margin_px=params.horizon_margin_px, person_margin=params.person_margin,
                         max_prediction_px=params.max_prediction_px, matching=params.matching,
                         fb_px=params.fb_px, max_strikes=params.max_strikes, seed=params.seed,
                         verify_height_m=params.verify_height_m, min_verified=params.min_verified)
        res = register_sequence(frames, scene["K"], scene["H_ground_ref"], int(scene.get("ref_frame", 0)),
                                boxes=boxes, params=cp)
        if not res.success:
            bad = np.flatnonzero(~res.valid)
            ctx.warn("chain_inliers_low", f"{len(bad)} frames had fewer than {params.min_inliers} ground "
                     "inliers and were bridged by interpolation; check the registration overlay or lower "
                     "min_inliers", frames=bad.tolist()[:50])
        ctx.log.info("%s", res.message)
        return {"registration": res.to_artefact()}
