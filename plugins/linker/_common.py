"""What every linker stage does first: hypotheses -> ground positions and world headings."""
from __future__ import annotations

import numpy as np

from keypose_flow.linking import check_hypotheses, ground_positions, world_headings


def prepare(inputs: dict, where: str) -> tuple[dict, np.ndarray, np.ndarray, float]:
    """(hypotheses, ground_xy (N, 2), heading (N,), fps) from the stage inputs."""
    hyp, reg, scene = inputs["hypotheses"], inputs["registration"], inputs["scene"]
    H = np.asarray(reg["H_ground"], float)
    check_hypotheses(hyp, H.shape[0], where)
    f = np.asarray(hyp["frame"], int)
    uv = np.stack([np.asarray(hyp["u"], float), np.asarray(hyp["v"], float)], 1).reshape(-1, 2)
    xy = ground_positions(f, uv, H) if len(f) else np.zeros((0, 2))
    hd = world_headings(f, xy, hyp["view_angle"], H, scene["K"]) if len(f) else np.zeros(0)
    return hyp, xy, hd, float(scene["fps"])


INPUTS = {"hypotheses": "detector hypotheses (frame, u, v, view_angle, score, key, alpha)",
          "registration": "H_ground (T, 3, 3)",
          "scene": "K, fps"}
OUTPUTS = {"track": "retained detections (frame, ground_xy, heading, alpha, key, hypothesis), rejected (N,), "
                    "traj_frame, traj_xy, traj_heading"}
