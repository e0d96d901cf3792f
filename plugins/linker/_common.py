"""What every linker stage does first: hypotheses -> ground positions and world headings."""
from __future__ import annotations

import numpy as np

from keypose_flow.linking import check_hypotheses, ground_positions, world_headings


def prepare(inputs: dict, where: str) -> tuple[dict, np.ndarray, np.ndarray, float]:
    """(hypotheses, ground_xy (N, 2), frame heading (N,), fps) from the stage inputs.

    The detector measures the hip line's heading; the linkers work with the motion model's *frame*
    heading (hip-line heading − the key posture's ``key_heading_offset``, docs/ARCHITECTURE.md), which
    is the direction of travel of a walk and stays constant over a golf swing. :func:`finish` puts the
    hip-line heading back into the track beside ``frame_heading``.
    """
    hyp, reg, scene = inputs["hypotheses"], inputs["registration"], inputs["scene"]
    H = np.asarray(reg["H_ground"], float)
    check_hypotheses(hyp, H.shape[0], where)
    f = np.asarray(hyp["frame"], int)
    uv = np.stack([np.asarray(hyp["u"], float), np.asarray(hyp["v"], float)], 1).reshape(-1, 2)
    xy = ground_positions(f, uv, H) if len(f) else np.zeros((0, 2))
    hd = world_headings(f, xy, hyp["view_angle"], H, scene["K"]) if len(f) else np.zeros(0)
    if len(f):
        hd = _wrap(hd - key_offsets(hyp)[np.asarray(hyp["key"], int)])
    return hyp, xy, hd, float(scene["fps"])


def key_offsets(hyp: dict) -> np.ndarray:
    """``key_heading_offset (K,)`` of the hypotheses (zeros for detectors that do not give it)."""
    K = len(np.asarray(hyp.get("key_names", [])).reshape(-1))
    off = np.asarray(hyp.get("key_heading_offset", np.zeros(K)), float).reshape(-1)
    return np.nan_to_num(off, nan=0.0) if off.size else np.zeros(max(K, 1))


def finish(track: dict, hyp: dict) -> dict:
    """Track artefact with ``frame_heading`` (what the linker estimated, the model frame heading) and
    ``heading`` turned back into the hip line's heading (what the detector and ground truth measure)."""
    out = dict(track)
    fh = np.asarray(track["heading"], float)
    out["frame_heading"] = fh
    if len(fh):
        out["heading"] = _wrap(fh + key_offsets(hyp)[np.asarray(track["key"], int)])
    return out


def model_cycle(motion_model: dict | None, hyp: dict, fps: float) -> tuple[float, float] | None:
    """(frames per cycle at ``fps``, walking speed m/s) predicted by the motion model for the α of
    the hypotheses (median over them), or None without a model or hypotheses."""
    if motion_model is None or len(np.asarray(hyp["frame"])) == 0:
        return None
    from keypose_flow.motion_model import MotionModel

    model = MotionModel.from_artefact(motion_model)
    alpha = np.asarray(hyp["alpha"], float).reshape(len(np.asarray(hyp["frame"])), -1)
    dur = np.asarray(model.cycle_duration(alpha), float).reshape(-1)
    stride = np.asarray(model.stride_length(alpha), float).reshape(-1)
    return float(np.median(dur) * fps), float(np.median(stride / np.maximum(dur, 1e-6)))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, float) + np.pi) % (2 * np.pi) - np.pi


INPUTS = {"hypotheses": "detector hypotheses (frame, u, v, view_angle, score, key, alpha)",
          "registration": "H_ground (T, 3, 3)",
          "scene": "K, fps",
          "motion_model": "optional: predicts the cycle length and speed from the hypotheses' α"}
OUTPUTS = {"track": "retained detections (frame, ground_xy, heading (hip line), frame_heading (model frame), "
                    "alpha, key, hypothesis), rejected (N,), "
                    "traj_frame, traj_xy, traj_heading"}
