"""Metrics on constructed data whose errors are known in closed form."""
import numpy as np
import pytest

from keypose_flow.evaluation import (detection_scores, evaluate_poses, match_key_poses, mpjpe,
                                     root_errors, timing_metrics, wrap_angle)


def _markers(T=10, J=15, seed=0):
    return np.random.default_rng(seed).normal(size=(T, J, 3))


def test_mpjpe_known_offset_absolute_and_relative():
    gt = _markers()
    # a constant 3-4-0 cm shift of the whole body: 50 mm absolute, 0 relative
    pred = gt + np.array([0.03, 0.04, 0.0])
    assert mpjpe(pred, gt) == pytest.approx(0.05)
    assert mpjpe(pred, gt, relative=True) == pytest.approx(0.0, abs=1e-12)
    # move only the right ankle (last marker) by 15 cm: relative error 0.15 / 15 = 1 cm per frame
    pred2 = gt.copy()
    pred2[:, -1, 2] += 0.15
    assert mpjpe(pred2, gt, relative=True) == pytest.approx(0.01)
    # moving the pelvis alone moves every relative marker
    pred3 = gt.copy()
    pred3[:, 0, 0] += 0.1
    assert mpjpe(pred3, gt, relative=True) == pytest.approx(0.1 * 14 / 15)


def test_mpjpe_respects_valid_mask_and_shapes():
    gt = _markers()
    pred = gt.copy()
    pred[5:] += np.array([1.0, 0, 0])
    valid = np.arange(10) < 5
    assert mpjpe(pred, gt, valid) == pytest.approx(0.0)
    assert mpjpe(pred, gt) == pytest.approx(0.5)
    assert np.isnan(mpjpe(pred, gt, np.zeros(10, bool)))
    with pytest.raises(ValueError, match="same frames"):
        mpjpe(pred[:, :14], gt)


def test_root_errors_mean_std_and_heading_wrap():
    T = 4
    gt_xy = np.zeros((T, 2))
    pred_xy = np.array([[0.1, -0.2], [-0.1, 0.2], [0.3, 0.0], [-0.3, 0.0]])
    gt_h = np.array([np.pi - 0.05, 0.0, 0.0, 0.0])
    pred_h = np.array([-np.pi + 0.05, np.radians(10), np.radians(-10), np.radians(20)])
    r = root_errors(pred_xy, gt_xy, pred_h, gt_h)
    assert r["root_dx_cm_mean"] == pytest.approx(20.0)
    assert r["root_dx_cm_std"] == pytest.approx(np.std([10, 10, 30, 30]))
    assert r["root_dy_cm_mean"] == pytest.approx(10.0)
    # 0.1 rad across the ±π seam, not 2π − 0.1
    assert r["heading_deg_mean"] == pytest.approx((np.degrees(0.1) + 10 + 10 + 20) / 4)


def test_heading_from_markers_hip_line():
    from keypose_flow.evaluation import heading_from_markers
    names = ["pelvis", "l_hip", "r_hip"]
    th = np.radians([0.0, 90.0, -135.0])
    left = np.stack([-np.sin(th), np.cos(th), np.zeros(3)], 1) * 0.1
    m = np.stack([np.zeros((3, 3)), left, -left], 1)
    assert np.allclose(heading_from_markers(m, names), th)
    with pytest.raises(ValueError, match="hip"):
        heading_from_markers(m, ["a", "b", "c"])


def test_wrap_angle_range():
    a = np.linspace(-10, 10, 1001)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_key_pose_precision_recall_tolerances():
    true_f = np.array([10, 40, 70])
    true_h = np.zeros(3)
    det_f = np.array([12, 11, 43, 70, 100])       # 12: ok; 11: duplicate of 10; 43: 3 frames off
    det_h = np.radians([0, 0, 0, 50, 0])           # 70 has a 50° heading error
    s = detection_scores(det_f, det_h, true_f, true_h, fps=25)
    assert s.n_matched == 1 and s.precision == pytest.approx(1 / 5) and s.recall == pytest.approx(1 / 3)
    # the one-to-one matching picks the closer duplicate (11)
    assert list(s.match) == [-1, 0, -1, -1, -1]
    # at 50 fps the tolerance doubles to 4 frames: 43 now matches 40
    s50 = detection_scores(det_f, det_h, true_f, true_h, fps=50)
    assert s50.n_matched == 2
    # 45° is inclusive
    s45 = detection_scores([70], [np.radians(45)], true_f, true_h, fps=25)
    assert s45.n_matched == 1


def test_key_pose_labels_and_empty():
    m = match_key_poses([10], [0.0], [10], [0.0], 25, det_key=np.array(["a"]), true_key=np.array(["b"]))
    assert m[0] == -1
    s = detection_scores([], [], [5], [0.0], fps=25)
    assert np.isnan(s.precision) and s.recall == 0.0


def test_evaluate_poses_and_timing():
    gt = _markers(T=6)
    pred = gt + np.array([0.0, 0.1, 0.0])
    root = gt[:, 0]
    metrics, per_frame = evaluate_poses(pred, gt, root + [0.0, 0.1, 0.0], root,
                                        np.full(6, 0.1), np.zeros(6), valid=np.arange(6) > 0)
    assert metrics["mpjpe_mm"] == pytest.approx(100.0)
    assert metrics["mpjpe_rel_mm"] == pytest.approx(0.0, abs=1e-9)
    assert metrics["root_dy_cm_mean"] == pytest.approx(10.0)
    assert metrics["heading_deg_mean"] == pytest.approx(np.degrees(0.1))
    assert metrics["n_frames_evaluated"] == 5 and metrics["coverage"] == pytest.approx(5 / 6)
    assert np.isnan(per_frame["mpjpe_mm"][0]) and per_frame["mpjpe_mm"][1] == pytest.approx(100.0)
    t = timing_metrics({"detect": 3.0, "refine/a": 1.0}, n_frames=8)
    assert t["time_s_total"] == 4.0 and t["time_s_per_frame"] == 0.5 and "time_s_refine_a" in t
