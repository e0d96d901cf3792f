"""The linker stages' ports, and what every linker does with them: hypotheses -> ground positions and
frame headings (:func:`prepare`), the core track -> the ``track`` artefact with hip-line headings
(:func:`finish`)."""
from __future__ import annotations

import numpy as np

from keypose_flow.artefacts import Hypotheses, Registration, Scene, Track
from keypose_flow.engine.stage import Port
from keypose_flow.linking import check_hypotheses, ground_positions, world_headings
from keypose_flow.motion_model import MotionModel


def prepare(inputs: dict, where: str) -> tuple[dict, np.ndarray, np.ndarray, float]:
    """(hypotheses, ground_xy (N, 2), frame heading (N,), fps) from the stage inputs.

    The detector measures the hip line's heading; the linkers work with the motion model's *frame*
    heading (hip-line heading − the key posture's ``key_heading_offset``, docs/ARCHITECTURE.md), which
    is the direction of travel of a walk and stays constant over a golf swing. :func:`finish` puts the
    hip-line heading back into the track beside ``frame_heading``.

    Parameters
    ----------
    inputs : dict
        ``hypotheses``, ``registration`` and ``scene`` artefacts (checked against their views).
    where : str
        The stage (``"linker/viterbi"``), for error messages.

    Returns
    -------
    hyp : dict
        The hypotheses artefact with canonical dtypes (int64 indices, float64 values).
    """
    hyp = Hypotheses.from_artefact(inputs["hypotheses"], f"{where}: input 'hypotheses'")
    reg = Registration.from_artefact(inputs["registration"], f"{where}: input 'registration'")
    scene = Scene.from_artefact(inputs["scene"], f"{where}: input 'scene'")
    art = hyp.to_artefact()
    check_hypotheses(art, reg.n_frames, where)
    f = hyp.frame
    uv = np.stack([hyp.u, hyp.v], 1)
    xy = ground_positions(f, uv, reg.H_ground) if len(f) else np.zeros((0, 2))
    hd = world_headings(f, xy, hyp.view_angle, reg.H_ground, scene.K) if len(f) else np.zeros(0)
    if len(f):
        hd = _wrap(hd - hyp.key_offsets()[hyp.key])
    return art, xy, hd, scene.fps


def key_offsets(hyp: dict) -> np.ndarray:
    """``key_heading_offset (K,)`` of a hypotheses artefact (zeros for detectors that do not give it).

    Reads only ``key_names`` and ``key_heading_offset`` (see :meth:`Hypotheses.key_offsets`)."""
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


def rival_fields(rival, hyp: dict) -> dict:
    """The ``rival_*`` fields of the track artefact (a candidate chain of the initialiser and the refiner):
    ``rival_ground_xy (R, 2)``, ``rival_frame_heading (R,)`` (model frame, what the linker estimated),
    ``rival_heading (R,)`` (hip line), ``rival_alpha (R, m)``, ``rival_key (R,)``, ``rival_hypothesis (R,)``
    of a core :class:`~keypose_flow.linking.Track` (``rival_frame`` is set by the stage)."""
    fh = np.asarray(rival.heading, float)
    key = np.asarray(rival.key, np.int64)
    return {"rival_ground_xy": np.asarray(rival.ground_xy, float).reshape(-1, 2),
            "rival_frame_heading": fh,
            "rival_heading": _wrap(fh + key_offsets(hyp)[key]) if len(fh) else fh,
            "rival_alpha": np.asarray(rival.alpha, float).reshape(len(fh), -1),
            "rival_key": key, "rival_hypothesis": np.asarray(rival.hypothesis, np.int64)}


def model_cycle(motion_model: dict | None, hyp: dict, fps: float) -> tuple[float, float] | None:
    """(frames per cycle at ``fps``, walking speed m/s) predicted by the motion model for the α of
    the hypotheses (median over them), or None without a model or hypotheses."""
    if motion_model is None or len(np.asarray(hyp["frame"])) == 0:
        return None
    model = MotionModel.from_artefact(motion_model)
    alpha = np.asarray(hyp["alpha"], float).reshape(len(np.asarray(hyp["frame"])), -1)
    dur = np.asarray(model.cycle_duration(alpha), float).reshape(-1)
    stride = np.asarray(model.stride_length(alpha), float).reshape(-1)
    return float(np.median(dur) * fps), float(np.median(stride / np.maximum(dur, 1e-6)))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, float) + np.pi) % (2 * np.pi) - np.pi


INPUTS = {"hypotheses": Port(Hypotheses, "detector hypotheses (frame, u, v, view_angle, score, key, alpha)"),
          "registration": Port(Registration, "H_ground (T, 3, 3)"),
          "scene": Port(Scene, "K, fps"),
          "motion_model": Port(MotionModel, "optional: predicts the cycle length and speed from the "
                                            "hypotheses' α")}
TRACK_DOC = ("retained detections (frame, ground_xy, heading (hip line), frame_heading (model frame), alpha, key, "
             "hypothesis), rejected (N,), traj_frame, traj_xy, traj_heading")
OUTPUTS = {"track": Port(Track, TRACK_DOC)}
