"""Error metrics of recovered motion against ground truth (the protocol of DESIGN.md).

All inputs are in code units (metres, radians, frames); the functions that report return the protocol's
units, named in every key: millimetres for 3-D joint errors, centimetres for root positions on the
ground, degrees for headings, seconds for time.

- **MPJPE**: mean Euclidean distance over frames and the 15 markers, world coordinates (absolute), and
  after subtracting the pelvis marker from both (relative).
- **Root** (Table I of the paper): mean and standard deviation over frames of ``|ΔX|``, ``|ΔY|`` of the
  root on the ground and of the absolute heading error (wrapped to [0°, 180°]).
- **Key-pose detection**: precision and recall. A detection is correct when it lies within ±2 frames at
  25 frames/s (the tolerance scales with the video's fps) of a true key pose and within 45° of that key
  pose's heading. Matching is one to one (greedy on frame distance), so duplicate detections of the same
  key pose count once as true and the others as false.
- **Time**: seconds per stage, their total, and seconds per frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .camera import apply_homography
from .params import param

__all__ = ["wrap_angle", "heading_from_markers", "joint_errors", "mpjpe", "root_errors", "match_key_poses",
           "KeyPoseScores", "detection_scores", "timing_metrics", "evaluate_poses",
           "PELVIS", "EvalConfig", "SceneEvaluation", "has_groundtruth", "evaluate_scene",
           "key_heading_offsets", "registration_ground_error", "hypothesis_headings", "headline"]

#: index of the pelvis among the 15 HumanEva markers (HumanEva order starts with the pelvis)
PELVIS = 0


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (radians) to (−π, π]."""
    a = np.asarray(a, float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def heading_from_markers(markers: np.ndarray, names) -> np.ndarray:
    """Heading of the hip line, from the left and right hip markers.

    The body's left is the horizontal part of (left hip − right hip) and the body faces
    ``(cos θ, sin θ)`` with ``left = (−sin θ, cos θ)`` (the convention of ``heading_from_joints``).
    Computing the heading of the estimate and of the truth by this one function makes the heading
    error independent of how a stage splits the body's yaw between its ``heading`` field and the
    root rotation of its pose (walking: the pelvis swings ±5–10° about the direction of travel;
    golf: the hips turn by 90° and more within the swing).

    Parameters
    ----------
    markers : ndarray of shape (T, J, 3)
        World metres.
    names : sequence of str, length J
        Marker names; the hips are found by name (``l_hip``/``lhip``/``left_hip`` …).

    Returns
    -------
    ndarray of shape (T,)
        Radians in (−π, π].
    """
    norm = [str(n).lower().replace("_", "").replace("left", "l").replace("right", "r") for n in names]
    try:
        li, ri = norm.index("lhip"), norm.index("rhip")
    except ValueError:
        raise ValueError(f"heading_from_markers: no left/right hip marker among {list(names)}; "
                         "pass the 15 HumanEva marker names") from None
    m = np.asarray(markers, float)
    left = m[:, li] - m[:, ri]
    return np.arctan2(-left[:, 0], left[:, 1])


def _check_markers(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, float)
    gt = np.asarray(gt, float)
    if pred.shape != gt.shape or pred.ndim != 3 or pred.shape[-1] != 3:
        raise ValueError(f"evaluation: predicted markers {pred.shape} and ground truth {gt.shape} must "
                         "both have shape (T, J, 3); crop both to the same frames and markers first")
    return pred, gt


def _frame_mask(valid: np.ndarray | None, T: int) -> np.ndarray:
    if valid is None:
        return np.ones(T, bool)
    valid = np.asarray(valid, bool)
    if valid.shape != (T,):
        raise ValueError(f"evaluation: valid mask has shape {valid.shape}, expected ({T},)")
    return valid


def joint_errors(pred: np.ndarray, gt: np.ndarray, relative: bool = False,
                 root_index: int = PELVIS) -> np.ndarray:
    """Per-frame, per-marker Euclidean errors.

    Parameters
    ----------
    pred, gt : ndarray of shape (T, J, 3)
        Predicted and true marker positions, world metres.
    relative : bool
        Subtract each frame's ``root_index`` marker from both before comparing (pelvis-relative).
    root_index : int
        Marker subtracted when ``relative``.

    Returns
    -------
    ndarray of shape (T, J)
        Errors in metres.
    """
    pred, gt = _check_markers(pred, gt)
    if relative:
        pred = pred - pred[:, root_index:root_index + 1]
        gt = gt - gt[:, root_index:root_index + 1]
    return np.linalg.norm(pred - gt, axis=-1)


def mpjpe(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None,
          relative: bool = False) -> float:
    """Mean per-joint position error over the valid frames.

    Parameters
    ----------
    pred, gt : ndarray of shape (T, J, 3)
        World metres.
    valid : ndarray of shape (T,) bool, optional
        Frames to include (default: all).
    relative : bool
        Pelvis-relative error instead of absolute.

    Returns
    -------
    float
        Metres; NaN when no frame is valid.
    """
    e = joint_errors(pred, gt, relative=relative)
    m = _frame_mask(valid, e.shape[0])
    return float(e[m].mean()) if m.any() else float("nan")


def root_errors(pred_xy: np.ndarray, gt_xy: np.ndarray, pred_heading: np.ndarray,
                gt_heading: np.ndarray, valid: np.ndarray | None = None) -> dict[str, float]:
    """Table-I root errors: |ΔX|, |ΔY| on the ground and the heading error.

    Parameters
    ----------
    pred_xy, gt_xy : ndarray of shape (T, 2) (or (T, 3); only X, Y are used)
        Root positions, world metres.
    pred_heading, gt_heading : ndarray of shape (T,)
        Headings about +z, radians.
    valid : ndarray of shape (T,) bool, optional

    Returns
    -------
    dict
        ``root_dx_cm_mean``, ``root_dx_cm_std``, ``root_dy_cm_mean``, ``root_dy_cm_std``,
        ``heading_deg_mean``, ``heading_deg_std`` (population standard deviation over frames);
        NaN when no frame is valid.
    """
    pred_xy = np.asarray(pred_xy, float)[..., :2]
    gt_xy = np.asarray(gt_xy, float)[..., :2]
    if pred_xy.shape != gt_xy.shape or pred_xy.ndim != 2:
        raise ValueError(f"root_errors: positions {pred_xy.shape} vs {gt_xy.shape}; both must be (T, 2)")
    ph = np.asarray(pred_heading, float)
    gh = np.asarray(gt_heading, float)
    if ph.shape != (len(pred_xy),) or gh.shape != ph.shape:
        raise ValueError(f"root_errors: headings {ph.shape}, {gh.shape} must be ({len(pred_xy)},)")
    m = _frame_mask(valid, len(pred_xy))
    d = np.abs(pred_xy - gt_xy)[m] * 100.0
    h = np.degrees(np.abs(wrap_angle(ph - gh)))[m]
    out = {}
    for key, x in (("root_dx_cm", d[:, 0]), ("root_dy_cm", d[:, 1]), ("heading_deg", h)):
        out[key + "_mean"] = float(x.mean()) if len(x) else float("nan")
        out[key + "_std"] = float(x.std()) if len(x) else float("nan")
    return out


def match_key_poses(det_frame: np.ndarray, det_heading: np.ndarray, true_frame: np.ndarray,
                    true_heading: np.ndarray, fps: float, frame_tol_25fps: float = 2.0,
                    heading_tol: float = np.radians(45.0), det_key: np.ndarray | None = None,
                    true_key: np.ndarray | None = None) -> np.ndarray:
    """One-to-one matching of detections to true key poses.

    Parameters
    ----------
    det_frame : ndarray of shape (N,)
        Frames of the detections.
    det_heading : ndarray of shape (N,)
        World headings of the detections, radians.
    true_frame, true_heading : ndarray of shape (K,)
        Frames and world headings (radians) of the true key poses.
    fps : float
        Frame rate of the video; the frame tolerance is ``frame_tol_25fps * fps / 25``.
    frame_tol_25fps : float
        Tolerance in frames at 25 frames/s (protocol: 2).
    heading_tol : float
        Heading tolerance, radians (protocol: 45°).
    det_key, true_key : ndarray of shape (N,) and (K,), optional
        Key-posture labels (e.g. names); when both are given a detection must also have the same label.

    Returns
    -------
    ndarray of shape (N,) int
        Index of the true key pose each detection is matched to, −1 when unmatched. Pairs are taken
        greedily by increasing frame distance (ties by heading error).
    """
    df = np.asarray(det_frame, float).ravel()
    dh = np.asarray(det_heading, float).ravel()
    tf = np.asarray(true_frame, float).ravel()
    th = np.asarray(true_heading, float).ravel()
    if df.shape != dh.shape or tf.shape != th.shape:
        raise ValueError("match_key_poses: frames and headings must have the same length "
                         f"(detections {df.shape} vs {dh.shape}, truth {tf.shape} vs {th.shape})")
    if fps <= 0:
        raise ValueError(f"match_key_poses: fps must be positive, got {fps}")
    match = np.full(len(df), -1, int)
    if len(df) == 0 or len(tf) == 0:
        return match
    tol = frame_tol_25fps * fps / 25.0
    dt = np.abs(df[:, None] - tf[None, :])
    dang = np.abs(wrap_angle(dh[:, None] - th[None, :]))
    ok = (dt <= tol + 1e-9) & (dang <= heading_tol + 1e-9)
    if det_key is not None and true_key is not None:
        dk = np.asarray(det_key).ravel()
        tk = np.asarray(true_key).ravel()
        ok &= dk[:, None] == tk[None, :]
    ii, jj = np.nonzero(ok)
    order = np.lexsort((dang[ii, jj], dt[ii, jj]))
    used_d = np.zeros(len(df), bool)
    used_t = np.zeros(len(tf), bool)
    for i, j in zip(ii[order], jj[order]):  # at most N*K candidate pairs, small
        if not used_d[i] and not used_t[j]:
            used_d[i] = used_t[j] = True
            match[i] = j
    return match


@dataclass(frozen=True)
class KeyPoseScores:
    """Key-pose detection scores.

    Attributes
    ----------
    precision, recall : float
        NaN when there is no detection (precision) or no true key pose (recall).
    n_detections, n_true, n_matched : int
    match : ndarray of shape (N,) int
        Index of the matched true key pose per detection, −1 if none.
    """

    precision: float
    recall: float
    n_detections: int
    n_true: int
    n_matched: int
    match: np.ndarray


def detection_scores(det_frame, det_heading, true_frame, true_heading, fps: float,
                     **kwargs) -> KeyPoseScores:
    """Precision and recall of key-pose detections (arguments of :func:`match_key_poses`)."""
    match = match_key_poses(det_frame, det_heading, true_frame, true_heading, fps, **kwargs)
    n_det = len(match)
    n_true = int(np.asarray(true_frame).size)
    n_ok = int((match >= 0).sum())
    return KeyPoseScores(precision=n_ok / n_det if n_det else float("nan"),
                         recall=n_ok / n_true if n_true else float("nan"),
                         n_detections=n_det, n_true=n_true, n_matched=n_ok, match=match)


def timing_metrics(stage_seconds: Mapping[str, float], n_frames: int) -> dict[str, float]:
    """Seconds per stage, their total and seconds per frame.

    Parameters
    ----------
    stage_seconds : mapping of stage id -> seconds
    n_frames : int

    Returns
    -------
    dict
        ``time_s_<stage id>`` for every stage (``/`` replaced by ``_``), ``time_s_total`` and
        ``time_s_per_frame``.
    """
    out = {f"time_s_{k.replace('/', '_')}": float(v) for k, v in stage_seconds.items()}
    total = float(sum(float(v) for v in stage_seconds.values()))
    out["time_s_total"] = total
    out["time_s_per_frame"] = total / n_frames if n_frames > 0 else float("nan")
    return out


def evaluate_poses(pred_markers: np.ndarray, gt_markers: np.ndarray, pred_root: np.ndarray,
                   gt_root: np.ndarray, pred_heading: np.ndarray, gt_heading: np.ndarray,
                   valid: np.ndarray | None = None) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """All pose metrics at once.

    Parameters
    ----------
    pred_markers, gt_markers : ndarray of shape (T, 15, 3)
        World metres.
    pred_root, gt_root : ndarray of shape (T, 3) or (T, 2)
        Root positions, world metres.
    pred_heading, gt_heading : ndarray of shape (T,)
        Radians.
    valid : ndarray of shape (T,) bool, optional
        Frames with a prediction (the poses artefact's ``valid``).

    Returns
    -------
    metrics : dict of float
        ``mpjpe_mm``, ``mpjpe_rel_mm``, ``mpjpe_mm_median``, the six root keys of :func:`root_errors`,
        ``n_frames_evaluated`` and ``coverage`` (fraction of frames evaluated).
    per_frame : dict of ndarray of shape (T,)
        ``mpjpe_mm``, ``mpjpe_rel_mm``, ``root_dx_cm``, ``root_dy_cm``, ``heading_deg`` (NaN on
        frames that are not valid).
    """
    e_abs = joint_errors(pred_markers, gt_markers).mean(axis=1) * 1000.0
    e_rel = joint_errors(pred_markers, gt_markers, relative=True).mean(axis=1) * 1000.0
    T = len(e_abs)
    m = _frame_mask(valid, T)
    metrics = {
        "mpjpe_mm": float(e_abs[m].mean()) if m.any() else float("nan"),
        "mpjpe_rel_mm": float(e_rel[m].mean()) if m.any() else float("nan"),
        "mpjpe_mm_median": float(np.median(e_abs[m])) if m.any() else float("nan"),
    }
    metrics.update(root_errors(pred_root, gt_root, pred_heading, gt_heading, m))
    metrics["n_frames_evaluated"] = int(m.sum())
    metrics["coverage"] = float(m.mean()) if T else float("nan")
    d = np.abs(np.asarray(pred_root, float)[:, :2] - np.asarray(gt_root, float)[:, :2]) * 100.0
    h = np.degrees(np.abs(wrap_angle(np.asarray(pred_heading, float) - np.asarray(gt_heading, float))))
    nan = ~m
    per_frame = {"mpjpe_mm": e_abs, "mpjpe_rel_mm": e_rel, "root_dx_cm": d[:, 0],
                 "root_dy_cm": d[:, 1], "heading_deg": h}
    per_frame = {k: np.where(nan, np.nan, v) for k, v in per_frame.items()}
    return metrics, per_frame


# ----------------------------------------------------------------------------- a whole scene
@dataclass
class EvalConfig:
    """Settings of :func:`evaluate_scene` (the ``evaluate/groundtruth`` stage's parameters)."""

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
    frames: str = param("all", "frames the pose metrics cover: 'all' (a frame the poses do not mark valid counts "
                        "with the pose the output holds there, what a user sees; `coverage` stays the valid "
                        "fraction and `mpjpe_covered_mm` the error over the valid frames) or 'valid' only",
                        choices=("all", "valid"))


@dataclass
class SceneEvaluation:
    """What :func:`evaluate_scene` found.

    Attributes
    ----------
    has_groundtruth : bool
        False when the scene carries no ``groundtruth`` group with markers (a real video): ``metrics``
        and ``per_frame`` are then empty; this is the normal case, not an error.
    metrics : dict of float or int
        Scalars in the protocol's units (mm, cm, degrees, fractions, counts).
    per_frame : dict of ndarray of shape (T,)
    detections : dict of ndarray
        ``track_match``, ``hyp_match`` (index of the matched true key pose or −1),
        ``track_ground_err_m``, where computed.
    notes : list of (code, message)
        Conditions a caller should report (``no_valid_frames``).
    """

    has_groundtruth: bool
    metrics: dict = field(default_factory=dict)
    per_frame: dict = field(default_factory=dict)
    detections: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def has_groundtruth(scene: Mapping) -> bool:
    """True when ``scene`` has a ``groundtruth`` group with ``markers`` (synthetic scenes)."""
    gt = scene.get("groundtruth")
    return isinstance(gt, Mapping) and "markers" in gt


def key_heading_offsets(motion_model: Mapping) -> dict[str, float]:
    """Hip-line heading of each key posture of the model, relative to the model's heading frame (rad).

    A detection's heading is that of the model frame of its template (for golf, the stance at address);
    the scene's ground truth gives the hip line. At the key postures they differ by these offsets
    (walking left_front about −6°; golf top about −46°, finish about +95°).

    Parameters
    ----------
    motion_model : mapping
        ``MotionModel.to_artefact()``.

    Returns
    -------
    dict of str -> float
        Key-posture name -> radians.
    """
    from .mocap import MARKER_NAMES
    from .motion_model import MotionModel

    model = MotionModel.from_artefact(dict(motion_model))
    mu = np.asarray(model.key_phases, float)
    alpha = np.repeat(np.asarray(model.train_coeffs, float).mean(axis=0, keepdims=True), len(mu), axis=0)
    mk = model.markers(mu, alpha, np.zeros((len(mu), 2)), np.zeros(len(mu)))
    return dict(zip([str(n) for n in model.key_names], heading_from_markers(mk, MARKER_NAMES).tolist()))


def registration_ground_error(H_est: np.ndarray, H_true: np.ndarray, root_pos: np.ndarray) -> np.ndarray:
    """Ground error of an estimated registration where it matters, at the person (metres per frame).

    The true ground point under the root is projected into each frame with the true homography and
    mapped back to the ground with the estimated one; the error is the distance between the two ground
    points (what a detection at the right pixel would be placed off by).

    Parameters
    ----------
    H_est, H_true : ndarray of shape (T, 3, 3)
        Ground -> pixels of frame t.
    root_pos : ndarray of shape (T, 3)
        True root, world metres.

    Returns
    -------
    ndarray of shape (T,)
        Metres.
    """
    X = np.asarray(root_pos, float)[:, None, :2]
    uv = apply_homography(np.asarray(H_true, float), X)
    back = apply_homography(np.linalg.inv(np.asarray(H_est, float)), uv)
    return np.linalg.norm(back - X, axis=-1)[:, 0]


def hypothesis_headings(hyp: Mapping, gt: Mapping) -> np.ndarray:
    """World heading of raw detector hypotheses: view angle φ plus the azimuth of the ray from the true
    camera of their frame to their ground point (radians, (N,))."""
    f = np.asarray(hyp["frame"], int)
    if len(f) == 0:
        return np.zeros(0)
    R, t = np.asarray(gt["R"], float)[f], np.asarray(gt["t"], float)[f]
    C = -np.einsum("nji,nj->ni", R, t)
    Hg = np.asarray(gt["H_ground"], float)[f]
    uv = np.stack([np.asarray(hyp["u"], float), np.asarray(hyp["v"], float)], 1)
    P = apply_homography(np.linalg.inv(Hg), uv[:, None, :])[:, 0]
    az = np.arctan2(P[:, 1] - C[:, 1], P[:, 0] - C[:, 0])
    return np.asarray(hyp["view_angle"], float) + az


def evaluate_scene(scene: Mapping, poses: Mapping, track: Mapping | None = None,
                   hypotheses: Mapping | None = None, registration: Mapping | None = None,
                   motion_model: Mapping | None = None, config: EvalConfig | None = None) -> SceneEvaluation:
    """The evaluation protocol of DESIGN.md on one scene.

    Parameters
    ----------
    scene : mapping
        The scene artefact; its ``groundtruth`` group (markers, marker_names, root_pos, heading,
        key_frames, key_names, R, t, H_ground, joints) is what is compared with. Without one the result
        says so (``has_groundtruth=False``) and carries no metrics.
    poses : mapping
        ``markers (T, 15, 3)``, ``root_pos (T, 3)``, ``heading (T,)``, ``valid (T,)``, optional
        ``joints`` (world metres, radians).
    track, hypotheses, registration, motion_model : mapping, optional
        Linker output (key-pose precision/recall of the retained detections, their ground error),
        detector output (precision/recall of the raw hypotheses), ground homographies (their error at
        the person), the motion model (only for ``key_heading="model"``).
    config : EvalConfig, optional

    Returns
    -------
    SceneEvaluation

    Raises
    ------
    ValueError
        When the poses do not cover the scene's frames, or ``key_heading="model"`` lacks what it needs.
    """
    cfg = config or EvalConfig()
    if not has_groundtruth(scene):
        return SceneEvaluation(has_groundtruth=False)
    gt = scene["groundtruth"]
    T = len(gt["markers"])
    if len(poses["markers"]) != T:
        raise ValueError(f"evaluate: poses cover {len(poses['markers'])} frames but the scene "
                         f"has {T}; connect the poses recovered from this scene")
    fps = float(scene["fps"])
    notes: list = []
    valid = np.asarray(poses.get("valid", np.ones(T, bool)), bool).copy()
    if cfg.skip_frames > 0:
        valid[:cfg.skip_frames] = False
        valid[T - cfg.skip_frames:] = False
    names15 = [str(n) for n in np.asarray(gt.get("marker_names", _marker_names())).astype(str)]
    if cfg.heading_from == "markers":
        ph = heading_from_markers(poses["markers"], names15)
        gh = heading_from_markers(gt["markers"], names15)
    else:
        ph, gh = np.asarray(poses["heading"], float), np.asarray(gt["heading"], float)
    scored = valid
    if cfg.frames == "all":
        scored = np.ones(T, bool)
        if cfg.skip_frames > 0:
            scored[:cfg.skip_frames] = False
            scored[T - cfg.skip_frames:] = False
    metrics, per_frame = evaluate_poses(poses["markers"], gt["markers"], poses["root_pos"], gt["root_pos"],
                                        ph, gh, scored)
    if cfg.frames == "all":
        metrics["coverage"] = float(np.asarray(poses.get("valid", np.ones(T, bool)), bool).mean()) if T else \
            float("nan")
        e = joint_errors(poses["markers"], gt["markers"]).mean(axis=1) * 1000.0
        metrics["mpjpe_covered_mm"] = float(e[valid].mean()) if valid.any() else float("nan")
    if metrics["n_frames_evaluated"] == 0:
        notes.append(("no_valid_frames", "no frame has a recovered pose; the pose metrics are NaN"))
    kf = np.asarray(gt.get("key_frames", np.zeros(0)), int)
    knames = np.asarray(gt.get("key_names", np.zeros(0, str))).astype(str)
    if cfg.detected_keys_only and hypotheses is not None and "key_names" in hypotheses \
            and len(knames) == len(kf):
        # only the key postures the detector looks for can be found (e.g. walking: left_front)
        keep = np.isin(knames, np.asarray(hypotheses["key_names"]).astype(str))
        kf, knames = kf[keep], knames[keep]
    hip = heading_from_markers(gt["markers"], names15)
    kh = hip[kf] if len(kf) else np.zeros(0)
    if cfg.key_heading == "model" and len(kf):
        if motion_model is None or len(knames) != len(kf):
            raise ValueError("evaluate: key_heading='model' needs the motion_model input and "
                             "the scene's key_names; connect motion_model or use key_heading='hip'")
        off = key_heading_offsets(motion_model)
        kh = kh - np.array([off.get(n, 0.0) for n in knames])
    tol = dict(fps=fps, frame_tol_25fps=cfg.frame_tol_25fps, heading_tol=np.radians(cfg.heading_tol_deg))
    det: dict = {}
    hyp_names = (np.asarray(hypotheses["key_names"]).astype(str)
                 if hypotheses is not None and "key_names" in hypotheses else None)
    if track is not None:
        kw = dict(tol)
        if cfg.match_key_names and len(knames) == len(kf) and hyp_names is not None:
            kw.update(det_key=hyp_names[np.asarray(track["key"], int)], true_key=knames)
        s = detection_scores(track["frame"], track["heading"], kf, kh, **kw)
        metrics.update(track_precision=s.precision, track_recall=s.recall,
                       track_n=s.n_detections, track_n_matched=s.n_matched)
        det["track_match"] = s.match
    if hypotheses is not None and len(kf):
        f = np.asarray(hypotheses["frame"], int)
        kw = dict(tol)
        if cfg.match_key_names and len(knames) == len(kf) and hyp_names is not None:
            kw.update(det_key=hyp_names[np.asarray(hypotheses["key"], int)], true_key=knames)
        s = detection_scores(f, hypothesis_headings(hypotheses, gt), kf, kh, **kw)
        metrics.update(hyp_precision=s.precision, hyp_recall=s.recall, hyp_n=s.n_detections,
                       hyp_n_matched=s.n_matched)
        det["hyp_match"] = s.match
    if registration is not None and "H_ground" in gt:
        e = registration_ground_error(registration["H_ground"], gt["H_ground"], gt["root_pos"])
        per_frame["registration_err_m"] = e
        metrics.update(registration_err_m_mean=float(np.nanmean(e)), registration_err_m_max=float(np.nanmax(e)))
    if track is not None and len(track["frame"]):
        f = np.asarray(track["frame"], int)
        d = np.linalg.norm(np.asarray(track["ground_xy"], float) - np.asarray(gt["root_pos"], float)[f, :2], axis=1)
        metrics.update(track_ground_err_m_mean=float(d.mean()), track_ground_err_m_max=float(d.max()))
        det["track_ground_err_m"] = d
    if "joints" in poses and "joints" in gt:
        # foot sliding (cm/s) and stance height (cm) of the recovered feet, with the ground truth's
        # stance labels, beside the ground truth's own values (keypose_flow.feet, issue 9)
        from .feet import evaluate_feet
        feet = evaluate_feet(dict(poses), dict(scene))
        metrics.update({k: v for k, v in feet.items()
                        if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)})
    metrics["n_true_key_poses"] = int(len(kf))
    metrics["n_frames"] = int(T)
    metrics = {k: (float(v) if isinstance(v, (float, np.floating)) else int(v)) for k, v in metrics.items()}
    return SceneEvaluation(has_groundtruth=True, metrics=metrics, per_frame=per_frame, detections=det,
                           notes=notes)


def headline(metrics: Mapping) -> str:
    """One line of the headline figures: MPJPE absolute and pelvis-relative (mm), root |ΔX|, |ΔY| (cm),
    heading (degrees), coverage; keys that are absent are left out ('' when none is present)."""
    parts = []
    if "mpjpe_mm" in metrics:
        parts.append(f"MPJPE {metrics['mpjpe_mm']:.1f} mm")
    if "mpjpe_rel_mm" in metrics:
        parts.append(f"pelvis-relative {metrics['mpjpe_rel_mm']:.1f} mm")
    if "root_dx_cm_mean" in metrics and "root_dy_cm_mean" in metrics:
        parts.append(f"root |dX| {metrics['root_dx_cm_mean']:.1f} cm |dY| {metrics['root_dy_cm_mean']:.1f} cm")
    if "heading_deg_mean" in metrics:
        parts.append(f"heading {metrics['heading_deg_mean']:.1f} deg")
    if "coverage" in metrics:
        parts.append(f"coverage {metrics['coverage']:.2f}")
    return ", ".join(parts)


def _marker_names() -> list[str]:
    from .mocap import MARKER_NAMES
    return list(MARKER_NAMES)
