"""``track/thin``: keep every n-th retained detection of a track (the paper's Fig. 21 experiment).

A pipeline-local stage, loaded through ``plugin_paths`` by the pipelines that need it
(``pipelines/experiments/walking_eval_thinned.yaml``); ``every: 1`` passes the track through unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param


@dataclass
class Params:
    every: int = param(1, "keep every n-th retained detection (1: all, 2: drop every other one)")
    offset: int = param(0, "index of the first detection kept")


class ThinTrack(Stage):
    """Drop retained detections at regular intervals; the dropped ones become rejected hypotheses."""

    kind, name, version = "track", "thin", "1"
    Params = Params
    inputs = {"track": "linker output (frame, ground_xy, heading, alpha, key, hypothesis, rejected, traj_*)"}
    outputs = {"track": "the same contract with fewer retained detections"}

    def run(self, inputs, params, ctx):
        if params.every < 1 or not 0 <= params.offset < params.every:
            raise ValueError(f"track/thin: need every >= 1 and 0 <= offset < every, got {params.every}, "
                             f"{params.offset}")
        tr = inputs["track"]
        K = len(tr["frame"])
        keep = np.zeros(K, bool)
        keep[params.offset::params.every] = True
        out = {k: v for k, v in tr.items()}
        for k, v in tr.items():  # every per-detection array (frame, heading, frame_heading, alpha, ...)
            if k != "rejected" and not k.startswith("traj_") and isinstance(v, np.ndarray) and v.ndim \
                    and len(v) == K:
                out[k] = v[keep]
        rejected = np.asarray(tr.get("rejected", np.zeros(0, bool)), bool).copy()
        hyp = np.asarray(tr["hypothesis"], int)[~keep]
        hyp = hyp[(hyp >= 0) & (hyp < len(rejected))]
        rejected[hyp] = True
        out["rejected"] = rejected
        if keep.sum() < 2:
            ctx.warn("few_detections", f"track/thin keeps {int(keep.sum())} of {K} detections")
        return {"track": out}
