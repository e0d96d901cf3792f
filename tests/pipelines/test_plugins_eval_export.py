"""evaluate/groundtruth and export/* stages called directly on a constructed scene with known errors."""
import json

import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.engine.stage import Context
from keypose_flow.export import decode_mp4, decode_png
from keypose_flow.export.images import array_to_bytes
from keypose_flow_plugins.evaluate.groundtruth import GroundTruthEvaluation
from keypose_flow_plugins.export.contact_sheet import ContactSheetExport
from keypose_flow_plugins.export.overlay import OverlayExport
from keypose_flow_plugins.export.sideview import SideViewExport
from keypose_flow_plugins.export.table import TableExport
from keypose_flow_plugins.export.trajectory import TrajectoryExport

from .test_export import NAMES, REST

T, W, H, FPS = 16, 160, 120, 25.0


@pytest.fixture(scope="module")
def scene():
    x = 1.2 * np.arange(T) / FPS
    root = np.stack([x, np.zeros(T), np.full(T, 1.0)], 1)
    markers = REST[None] + np.stack([x, np.zeros(T), np.zeros(T)], 1)[:, None]
    K = intrinsics(150.0, W, H)
    R, t = zip(*[look_at([0.6 + 0.02 * i, -5.0, 1.6], [0.6 + 0.02 * i, 0.0, 0.8]) for i in range(T)])
    R, t = np.array(R), np.array(t)
    Hg = np.stack([Camera(K, R[i], t[i], W, H).ground_homography() for i in range(T)])
    return {"frames": np.full((T, H, W, 3), 90, np.uint8), "fps": FPS, "width": W, "height": H, "K": K,
            "ref_frame": 0, "H_ground_ref": Hg[0], "static_camera": False, "name": "toy",
            "groundtruth": {"markers": markers, "marker_names": np.array(NAMES), "root_pos": root,
                            "heading": np.zeros(T), "key_frames": np.array([2, 8, 14]),
                            "key_names": np.array(["a", "b", "a"]), "R": R, "t": t,
                            "K": np.broadcast_to(K, (T, 3, 3)).copy(), "H_ground": Hg}}


@pytest.fixture(scope="module")
def poses(scene):
    gt = scene["groundtruth"]
    valid = np.ones(T, bool)
    valid[0] = False
    return {"phase": np.linspace(0, 1, T), "alpha": np.zeros((T, 5)),
            "root_pos": gt["root_pos"] + [0.0, 0.05, 0.0], "heading": np.full(T, np.radians(4.0)),
            "markers": gt["markers"] + [0.0, 0.05, 0.0], "valid": valid,
            "rotations": np.zeros((T, 31, 3)), "joints": np.zeros((T, 31, 3))}


def test_evaluate_groundtruth_metrics(scene, poses):
    gt = scene["groundtruth"]
    track = {"frame": np.array([2, 9, 13]), "heading": np.radians([0.0, 10.0, 60.0]),
             "ground_xy": gt["root_pos"][[2, 9, 13], :2], "key": np.array([0, 1, 0])}
    # hypotheses: the true person pixel and view angle at frames 2 and 8, and one far in time
    f = np.array([2, 8, 5])
    foot = np.concatenate([gt["root_pos"][f, :2], np.ones((3, 1))], 1)
    uvw = np.einsum("nij,nj->ni", gt["H_ground"][f], foot)
    uv = uvw[:, :2] / uvw[:, 2:]
    C = -np.einsum("nji,nj->ni", gt["R"][f], gt["t"][f])
    az = np.arctan2(gt["root_pos"][f, 1] - C[:, 1], gt["root_pos"][f, 0] - C[:, 0])
    hyp = {"frame": f, "u": uv[:, 0], "v": uv[:, 1], "view_angle": 0.0 - az, "key": np.array([0, 1, 0])}
    Hs = gt["H_ground"].copy()
    Hs[:, :, 2] += Hs[:, :, 0] * 0.3  # the estimate maps ground (X, Y) where the truth maps (X + 0.3, Y)
    reg = {"H_ground": Hs}
    out = GroundTruthEvaluation().run({"scene": scene, "poses": poses, "track": track, "hypotheses": hyp,
                                       "registration": reg},
                                      GroundTruthEvaluation.Params(), Context("eval"))
    m = out["evaluation"]["metrics"]
    assert m["mpjpe_mm"] == pytest.approx(50.0) and m["mpjpe_rel_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["root_dy_cm_mean"] == pytest.approx(5.0) and m["root_dx_cm_mean"] == pytest.approx(0.0)
    # the hip lines of estimate and truth agree (the estimate is a translated copy)...
    assert m["heading_deg_mean"] == pytest.approx(0.0, abs=1e-9)
    # ...while the poses' `heading` field is 4° off
    m2 = GroundTruthEvaluation().run({"scene": scene, "poses": poses}, GroundTruthEvaluation.Params(
        heading_from="poses"), Context("eval"))["evaluation"]["metrics"]
    assert m2["heading_deg_mean"] == pytest.approx(4.0)
    # the pose metrics cover every frame by default (frames: all); coverage is the valid fraction
    assert m["n_frames_evaluated"] == T and m["coverage"] == pytest.approx((T - 1) / T)
    m3 = GroundTruthEvaluation().run({"scene": scene, "poses": poses}, GroundTruthEvaluation.Params(
        frames="valid"), Context("eval"))["evaluation"]["metrics"]
    assert m3["n_frames_evaluated"] == T - 1
    assert m["track_precision"] == pytest.approx(2 / 3) and m["track_recall"] == pytest.approx(2 / 3)
    assert m["registration_err_m_mean"] == pytest.approx(0.3) and m["registration_err_m_max"] == pytest.approx(0.3)
    assert m["track_ground_err_m_mean"] == pytest.approx(0.0)
    assert m["hyp_n_matched"] == 2 and m["hyp_recall"] == pytest.approx(2 / 3)
    assert all(isinstance(v, (int, float)) for v in m.values())
    # the headline figures are one information record, printed in the run summary
    ctx = Context("eval")
    GroundTruthEvaluation().run({"scene": scene, "poses": poses}, GroundTruthEvaluation.Params(), ctx)
    (d,) = [d for d in ctx.diagnostics if d.code == "metrics"]
    assert "MPJPE 50.0 mm" in d.message and "pelvis-relative 0.0 mm" in d.message
    assert "|dY| 5.0 cm" in d.message and d.details["mpjpe_mm"] == pytest.approx(50.0)


def test_evaluate_without_groundtruth_is_not_an_error(scene, poses):
    """A real video has no ground truth: a named diagnostic, no metrics, no exception."""
    for gt in (None, {}, {"key_frames": np.array([3])}):
        ctx = Context("eval")
        out = GroundTruthEvaluation().run({"scene": {**scene, "groundtruth": gt, "name": "clip"},
                                           "poses": poses}, GroundTruthEvaluation.Params(), ctx)["evaluation"]
        assert out["has_groundtruth"] is False and "metrics" not in out and out["scene_name"] == "clip"
        assert [d.code for d in ctx.diagnostics] == ["no_ground_truth"]
    sc = {k: v for k, v in scene.items() if k != "groundtruth"}
    ctx = Context("eval")
    out = GroundTruthEvaluation().run({"scene": sc, "poses": poses}, GroundTruthEvaluation.Params(), ctx)
    assert out["evaluation"]["has_groundtruth"] is False and ctx.diagnostics[0].code == "no_ground_truth"


def test_key_heading_offsets_of_the_shipped_models():
    from keypose_flow.motion_model import load_shipped
    from keypose_flow_plugins.evaluate.groundtruth import key_heading_offsets
    golf = key_heading_offsets(load_shipped("golf").to_artefact())
    assert abs(golf["address"]) < np.radians(10)
    assert golf["finish"] > np.radians(45)  # the hips have turned towards the target
    walk = key_heading_offsets(load_shipped("walking").to_artefact())
    assert abs(walk["left_front"]) < np.radians(15)


def test_export_stages_write_and_keep_bytes(scene, poses, tmp_path):
    reg = {"H_ground": scene["groundtruth"]["H_ground"]}
    ctx = Context("export")
    v = OverlayExport().run({"scene": scene, "poses": poses, "registration": reg},
                            OverlayExport.Params(out_dir=str(tmp_path)), ctx)["video"]
    assert v["path"] and open(v["path"], "rb").read() == array_to_bytes(v["bytes"])
    assert decode_mp4(v["bytes"]).shape == (T, H, W, 3)
    s = ContactSheetExport().run({"scene": scene, "poses": poses, "registration": reg},
                                 ContactSheetExport.Params(n_frames=4, cols=2, thumb_width=80), ctx)["image"]
    c = ContactSheetExport().run({"scene": scene, "poses": poses, "registration": reg},
                                 ContactSheetExport.Params(n_frames=3, cols=3, thumb_width=30, crop=True), ctx)["image"]
    assert decode_png(c["bytes"]).shape == (40, 3 * 30 + 4, 3)
    assert s["path"] == "" and decode_png(s["bytes"]).shape == (2 * 60 + 2, 2 * 80 + 2, 3)
    sv = SideViewExport().run({"scene": scene, "poses": poses},
                              SideViewExport.Params(out_dir=str(tmp_path), size=64, strip_frames=3), ctx)
    assert decode_png(sv["strip"]["bytes"]).shape == (64, 192, 3)
    tr = TrajectoryExport().run({"scene": scene, "poses": poses}, TrajectoryExport.Params(), ctx)
    assert decode_png(tr["image"]["bytes"]).ndim == 3
    assert np.nanmean(tr["speed"]["speed_mps"]) == pytest.approx(1.2, abs=0.05)
    tb = TableExport().run({"scene": scene, "poses": poses}, TableExport.Params(out_dir=str(tmp_path)), ctx)
    assert json.loads(array_to_bytes(tb["json"]["bytes"]))["meta"]["fps"] == FPS
    assert (tmp_path / "poses.csv").read_bytes() == array_to_bytes(tb["csv"]["bytes"])
    # a moving camera without registration is a wiring mistake, named as such
    with pytest.raises(ValueError, match="registration"):
        OverlayExport().run({"scene": scene, "poses": poses}, OverlayExport.Params(), ctx)


def test_evaluate_reports_foot_sliding_against_the_truth():
    """Feet planted in the truth, dragged at 10 cm/s in the estimate: the metrics say so (issue 9)."""
    from keypose_flow.mocap import forward_kinematics, markers_from_joints
    from keypose_flow.mocap.standard import standard_skeleton

    sk = standard_skeleton()
    n = 50
    J, _ = forward_kinematics(sk, np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros((n, len(sk.bone_names), 3)))
    ball = J[0, [sk.bone_names.index("lfoot"), sk.bone_names.index("rfoot")], 2].min()
    J = J - [0.0, 0.0, ball - 0.034]                      # the balls of the feet at their planted height
    drag = J + np.stack([0.1 * np.arange(n) / FPS, np.zeros(n), np.zeros(n)], 1)[:, None]
    mk = markers_from_joints(sk, J)
    scene = {"fps": FPS, "groundtruth": {"markers": mk, "joints": J, "root_pos": J[:, 0],
                                          "heading": np.zeros(n), "key_frames": np.zeros(0, int),
                                          "key_names": np.zeros(0, str)}}
    poses = {"markers": markers_from_joints(sk, drag), "joints": drag, "root_pos": drag[:, 0],
             "heading": np.zeros(n), "valid": np.ones(n, bool)}
    m = GroundTruthEvaluation().run({"scene": scene, "poses": poses}, GroundTruthEvaluation.Params(),
                                    Context("eval"))["evaluation"]["metrics"]
    assert m["gt_foot_sliding_cm_s"] == pytest.approx(0.0, abs=0.1)
    assert m["foot_sliding_cm_s"] == pytest.approx(10.0, abs=0.5)
