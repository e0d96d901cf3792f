"""``evaluate/groundtruth``: the evaluation protocol of DESIGN.md against a scene's ``groundtruth`` group.

Seconds per stage are not known to a stage (stages are pure; the engine times them): they come from the
run manifest (``cache/runs/*.json``), which ``tools/make_results.py`` reads with
:func:`keypose_flow.evaluation.timing_metrics`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.camera import apply_homography
from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.evaluation import detection_scores, evaluate_poses, heading_from_markers
from keypose_flow.feet import evaluate_feet
from keypose_flow.mocap import MARKER_NAMES


@dataclass
class Params:
    frame_tol_25fps: float = param(2.0, "key-pose frame tolerance, frames at 25 frames/s (scaled to the video's fps)")
    heading_tol_deg: float = param(45.0, "key-pose heading tolerance, degrees")
    match_key_names: bool = param(False, "a detection must also carry the true key posture's name")
    detected_keys_only: bool = param(True, "count only true key poses whose posture the detector looks for "
                                     "(the hypotheses' key_names)")
    key_heading: str = param("hip", "true heading a key-pose detection is compared with: the hip line at its "
                             "frame (docs/ARCHITECTURE.md's heading, what the detector's view angle measures), "
                             "or the motion model's frame (hip line minus the key posture's own hip turn; "
                             "needs motion_model)", choices=("hip", "model"))
    heading_from: str = param("markers", "heading compared: the hip line of the estimated and true markers "
                              "(one definition for both), or the poses' `heading` field against the truth's",
                              choices=("markers", "poses"))
    skip_frames: int = param(0, "frames at each end left out of the pose metrics (spline end effects)")


def key_heading_offsets(motion_model: dict) -> dict[str, float]:
    """Hip-line heading of each key posture of the model, relative to the model's heading frame (rad).

    A detection's heading is that of the model frame of its template (for golf, the stance at address);
    the scene's ground truth gives the hip line. At the key postures they differ by these offsets
    (walking left_front about −6°; golf top about −46°, finish about +95°).
    """
    from keypose_flow.motion_model import MotionModel

    model = MotionModel.from_artefact(motion_model)
    mu = np.asarray(model.key_phases, float)
    alpha = np.repeat(np.asarray(model.train_coeffs, float).mean(axis=0, keepdims=True), len(mu), axis=0)
    mk = model.markers(mu, alpha, np.zeros((len(mu), 2)), np.zeros(len(mu)))
    return dict(zip([str(n) for n in model.key_names], heading_from_markers(mk, MARKER_NAMES).tolist()))


def registration_ground_error(H_est: np.ndarray, H_true: np.ndarray, root_pos: np.ndarray) -> np.ndarray:
    """Ground error of an estimated registration where it matters, at the person (metres per frame).

    The true ground point under the root is projected into each frame with the true homography and
    mapped back to the ground with the estimated one; the error is the distance between the two ground
    points (what a detection at the right pixel would be placed off by).
    """
    X = np.asarray(root_pos, float)[:, None, :2]
    uv = apply_homography(np.asarray(H_true, float), X)
    back = apply_homography(np.linalg.inv(np.asarray(H_est, float)), uv)
    return np.linalg.norm(back - X, axis=-1)[:, 0]


class GroundTruthEvaluation(Stage):
    """Errors of recovered poses (and key-pose detections) against ground truth."""

    kind, name, version = "evaluate", "groundtruth", "2"
    Params = Params
    inputs = {"scene": "scene with a `groundtruth` group (markers, root_pos, heading, key_frames, R, t)",
              "poses": "recovered poses (T frames, world metres)",
              "track": "linker output: retained key-pose detections (frame, heading)",
              "hypotheses": "detector output: all hypotheses (frame, u, v, view_angle)",
              "registration": "estimated ground homographies: their error at the person is reported",
              "motion_model": "the motion model (only for key_heading='model')"}
    optional_inputs = frozenset({"track", "hypotheses", "motion_model", "registration"})
    outputs = {"evaluation": "group `metrics` of scalars (mm, cm, degrees, seconds, fractions) and "
                             "group `per_frame` of (T,) arrays"}

    def run(self, inputs, params, ctx: Context):
        scene, poses = inputs["scene"], inputs["poses"]
        gt = scene.get("groundtruth")
        if not isinstance(gt, dict) or "markers" not in gt:
            raise ValueError("evaluate/groundtruth: the scene has no `groundtruth` group with markers; use a "
                             "synthetic scene (source/synthetic) or drop the evaluate stage for real video")
        T = len(gt["markers"])
        if len(poses["markers"]) != T:
            raise ValueError(f"evaluate/groundtruth: poses cover {len(poses['markers'])} frames but the scene "
                             f"has {T}; connect the poses recovered from this scene")
        fps = float(scene["fps"])
        valid = np.asarray(poses.get("valid", np.ones(T, bool)), bool).copy()
        if params.skip_frames > 0:
            valid[:params.skip_frames] = False
            valid[T - params.skip_frames:] = False
        if params.heading_from == "markers":
            names = [str(n) for n in np.asarray(gt.get("marker_names", MARKER_NAMES)).astype(str)]
            ph = heading_from_markers(poses["markers"], names)
            gh = heading_from_markers(gt["markers"], names)
        else:
            ph, gh = np.asarray(poses["heading"], float), np.asarray(gt["heading"], float)
        metrics, per_frame = evaluate_poses(poses["markers"], gt["markers"], poses["root_pos"], gt["root_pos"],
                                            ph, gh, valid)
        if metrics["n_frames_evaluated"] == 0:
            ctx.warn("no_valid_frames", "no frame has a recovered pose; the pose metrics are NaN",
                     n_frames=T)
        kf = np.asarray(gt.get("key_frames", np.zeros(0)), int)
        knames = np.asarray(gt.get("key_names", np.zeros(0, str))).astype(str)
        if params.detected_keys_only and "hypotheses" in inputs and "key_names" in inputs["hypotheses"] \
                and len(knames) == len(kf):
            # only the key postures the detector looks for can be found (e.g. walking: left_front)
            keep = np.isin(knames, np.asarray(inputs["hypotheses"]["key_names"]).astype(str))
            kf, knames = kf[keep], knames[keep]
        names15 = [str(n) for n in np.asarray(gt.get("marker_names", MARKER_NAMES)).astype(str)]
        hip = heading_from_markers(gt["markers"], names15)
        kh = hip[kf] if len(kf) else np.zeros(0)
        if params.key_heading == "model" and len(kf):
            if "motion_model" not in inputs or len(knames) != len(kf):
                raise ValueError("evaluate/groundtruth: key_heading='model' needs the motion_model input and "
                                 "the scene's key_names; connect motion_model or use key_heading='hip'")
            off = key_heading_offsets(inputs["motion_model"])
            kh = kh - np.array([off.get(n, 0.0) for n in knames])
        tol = dict(fps=fps, frame_tol_25fps=params.frame_tol_25fps, heading_tol=np.radians(params.heading_tol_deg))
        out_det = {}
        if "track" in inputs:
            tr = inputs["track"]
            kw = dict(tol)
            if params.match_key_names and len(knames) == len(kf) and "key_names" in inputs.get("hypotheses", {}):
                names = np.asarray(inputs["hypotheses"]["key_names"]).astype(str)
                kw.update(det_key=names[np.asarray(tr["key"], int)], true_key=knames)
            s = detection_scores(tr["frame"], tr["heading"], kf, kh, **kw)
            metrics.update(track_precision=s.precision, track_recall=s.recall,
                           track_n=s.n_detections, track_n_matched=s.n_matched)
            out_det["track_match"] = s.match
        if "hypotheses" in inputs and len(kf):
            s = self._hypothesis_scores(inputs["hypotheses"], gt, kf, kh, knames, params, tol)
            metrics.update(hyp_precision=s.precision, hyp_recall=s.recall, hyp_n=s.n_detections,
                           hyp_n_matched=s.n_matched)
            out_det["hyp_match"] = s.match
        if "registration" in inputs and "H_ground" in gt:
            e = registration_ground_error(inputs["registration"]["H_ground"], gt["H_ground"], gt["root_pos"])
            per_frame["registration_err_m"] = e
            metrics.update(registration_err_m_mean=float(np.nanmean(e)), registration_err_m_max=float(np.nanmax(e)))
        if "track" in inputs and len(inputs["track"]["frame"]):
            tr = inputs["track"]
            f = np.asarray(tr["frame"], int)
            d = np.linalg.norm(np.asarray(tr["ground_xy"], float) - np.asarray(gt["root_pos"], float)[f, :2], axis=1)
            metrics.update(track_ground_err_m_mean=float(d.mean()), track_ground_err_m_max=float(d.max()))
            out_det["track_ground_err_m"] = d
        if "joints" in poses and "joints" in gt:
            # foot sliding (cm/s) and stance height (cm) of the recovered feet, with the ground truth's
            # stance labels, beside the ground truth's own values (keypose_flow.feet, issue 9)
            feet = evaluate_feet(poses, scene)
            metrics.update({k: v for k, v in feet.items()
                            if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)})
        metrics["n_true_key_poses"] = int(len(kf))
        metrics["n_frames"] = int(T)
        metrics = {k: (float(v) if isinstance(v, (float, np.floating)) else int(v)) for k, v in metrics.items()}
        return {"evaluation": {"metrics": metrics, "per_frame": per_frame, **out_det,
                               "scene_name": str(scene.get("name", "")),
                               "trial": str(gt.get("trial", ""))}}

    @staticmethod
    def _hypothesis_scores(hyp, gt, kf, kh, knames, params, tol):
        """Raw detector hypotheses: view angle φ -> world heading with the true camera of their frame."""
        f = np.asarray(hyp["frame"], int)
        if len(f) == 0:
            return detection_scores([], [], kf, kh, **tol)
        R, t = np.asarray(gt["R"], float)[f], np.asarray(gt["t"], float)[f]
        C = -np.einsum("nji,nj->ni", R, t)
        Hg = np.asarray(gt["H_ground"], float)[f]
        uv = np.stack([np.asarray(hyp["u"], float), np.asarray(hyp["v"], float)], 1)
        P = apply_homography(np.linalg.inv(Hg), uv[:, None, :])[:, 0]
        az = np.arctan2(P[:, 1] - C[:, 1], P[:, 0] - C[:, 0])
        heading = np.asarray(hyp["view_angle"], float) + az
        kw = dict(tol)
        if params.match_key_names and len(knames) == len(kf) and "key_names" in hyp:
            kw.update(det_key=np.asarray(hyp["key_names"]).astype(str)[np.asarray(hyp["key"], int)],
                      true_key=knames)
        return detection_scores(f, heading, kf, kh, **kw)
