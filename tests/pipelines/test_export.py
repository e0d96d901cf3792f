"""Export modules: files open and decode, projections agree with the Camera class, tables round-trip."""
import json

import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.export import (camera_from_ground_homography, decode_mp4, decode_png, encode_mp4,
                                 encode_png, marker_bones, project_points)
from keypose_flow.export.contact import contact_sheet, pick_frames
from keypose_flow.export.overlay import overlay_frames
from keypose_flow.export.sideview import side_axis, sideview_frames
from keypose_flow.export.tables import pose_table, read_csv, to_csv, to_json
from keypose_flow.export.trajectory import instantaneous_speed, trajectory_figure

NAMES = ["pelvis", "thorax", "head", "lshoulder", "lelbow", "lwrist", "rshoulder", "relbow", "rwrist",
         "lhip", "lknee", "lankle", "rhip", "rknee", "rankle"]
REST = np.array([[0, 0, 1.0], [0, 0, 1.4], [0, 0, 1.75], [0, .2, 1.45], [0, .25, 1.15], [0, .28, .9],
                 [0, -.2, 1.45], [0, -.25, 1.15], [0, -.28, .9], [0, .1, .95], [0, .1, .5], [0, .1, .08],
                 [0, -.1, .95], [0, -.1, .5], [0, -.1, .08]])


def _walk(T=20, fps=25.0, v=1.2):
    x = v * np.arange(T) / fps
    markers = REST[None] + np.stack([x, np.zeros(T), np.zeros(T)], 1)[:, None]
    return markers, np.stack([x, np.zeros(T)], 1), np.zeros(T)


def _cameras(T, w=160, h=120):
    K = intrinsics(150.0, w, h)
    Rs, ts = [], []
    for i in range(T):
        R, t = look_at([0.05 * i, -5.0, 1.6], [0.05 * i, 0.0, 1.0])
        Rs.append(R), ts.append(t)
    return K, np.array(Rs), np.array(ts)


def test_marker_bones_from_names_any_order_and_spelling():
    b = marker_bones(NAMES)
    assert len(b) == 14  # a tree over 15 markers
    alt = ["Right_Ankle", "left_knee", "Pelvis", "Thorax", "head_top"]
    b2 = marker_bones(alt)
    assert {tuple(x) for x in b2} == {(2, 3), (3, 4)}
    with pytest.raises(ValueError, match="cannot read marker name"):
        marker_bones(["pelvis", "tail"])


def test_camera_from_ground_homography_recovers_pose_and_projection():
    T = 5
    K, R, t = _cameras(T)
    H = np.stack([Camera(K, R[i], t[i], 160, 120).ground_homography() for i in range(T)])
    H *= -3.7  # homographies are defined up to scale, including its sign
    R2, t2 = camera_from_ground_homography(K, H)
    assert np.allclose(R2, R, atol=1e-9) and np.allclose(t2, t, atol=1e-9)
    X = np.random.default_rng(1).normal(size=(T, 7, 3)) + [0, 0, 1]
    uv, z = project_points(K, R2, t2, X)
    uv_ref, _ = Camera(K, R[2], t[2], 160, 120).project(X[2])
    assert np.allclose(uv[2], uv_ref)


def test_png_and_overlay_mp4_decode(tmp_path):
    T = 12
    markers, root, head = _walk(T)
    K, R, t = _cameras(T)
    frames = np.full((T, 120, 160, 3), 40, np.uint8)
    ov = overlay_frames(frames, markers, K, R, t, NAMES, gt_markers=markers + 0.05)
    assert ov.shape == frames.shape and (frames == 40).all()  # input untouched
    # the skeleton is drawn where the pelvis projects
    uv, _ = project_points(K, R, t, markers)
    u, v = np.round(uv[3, 0]).astype(int)
    assert np.abs(ov[3, v - 2:v + 3, u - 2:u + 3].astype(int) - 40).max() > 50
    png = encode_png(ov[0])
    assert np.array_equal(decode_png(png), ov[0]) and png[:8] == b"\x89PNG\r\n\x1a\n"
    path = tmp_path / "o.mp4"
    data = encode_mp4(ov, 25.0, path)
    assert path.read_bytes() == data
    back = decode_mp4(np.frombuffer(data, np.uint8))
    assert back.shape == ov.shape
    assert np.abs(back.astype(int) - ov.astype(int)).mean() < 8  # lossy but the same picture


def test_sideview_contact_sheet_and_trajectory():
    T = 25
    markers, root, head = _walk(T)
    assert np.allclose(side_axis(root), [1, 0])
    assert np.allclose(side_axis(np.zeros((T, 2)), np.full(T, np.pi / 2)), [0, 1], atol=1e-9)
    sv = sideview_frames(markers, NAMES, root, size=(120, 100))
    assert sv.shape == (T, 120, 100, 3)
    # the person is drawn near the centre column, feet near the ground line
    ink = (sv[5] < 200).any(axis=2)
    cols = np.nonzero(ink[20:100].any(axis=0))[0]
    assert abs(cols.mean() - 50) < 15
    idx = pick_frames(T, 8, valid=np.arange(T) >= 5)
    assert idx[0] == 5 and idx[-1] == T - 1 and len(idx) == 8
    sheet = contact_sheet(sv, idx, cols=4, thumb_width=50)
    assert sheet.shape == (2 * 60 + 2, 4 * 50 + 6, 3)
    sp = instantaneous_speed(root, 25.0)
    assert np.allclose(sp[3:-3], 1.2, atol=1e-6)
    png = trajectory_figure(root, head, 25.0, gt_xy=root + 0.05, gt_heading=head, detections_xy=root[::10])
    img = decode_png(png)
    assert img.shape[0] > 200 and img.shape[1] > 400


def test_pose_table_csv_json_roundtrip():
    T = 6
    markers, root, head = _walk(T)
    poses = {"phase": np.linspace(0, 1, T), "alpha": np.ones((T, 5)), "root_pos": markers[:, 0],
             "heading": head, "markers": markers, "valid": np.arange(T) > 0}
    cols, rows = pose_table(poses, NAMES, 25.0)
    assert len(cols) == 9 + 5 + 45 and rows.shape == (T, len(cols))
    assert cols[3] == "frame_kind" and np.all(rows[:, 3] == 0)     # absent: all 0 (refined)
    cols2, rows2 = read_csv(to_csv(cols, rows))
    assert cols2 == cols and np.allclose(rows2, rows, atol=1e-6)
    j = json.loads(to_json(cols, rows, {"fps": 25.0}))
    assert j["frames"][0]["valid"] is False and j["frames"][2]["lankle_z_m"] == pytest.approx(0.08)


def test_person_crops_centre_the_person():
    from keypose_flow.export.contact import person_crops
    img = np.zeros((2, 100, 200, 3), np.uint8)
    img[:, 40:60, 150:160] = 255  # a white "person" 20 px tall at u 150-160
    uv = np.array([[[150, 40], [160, 60]], [[np.nan, np.nan], [np.nan, np.nan]]], float)
    c = person_crops(img, uv, size=(40, 30), margin=0.25)
    assert c.shape == (2, 40, 30, 3)
    ink = np.nonzero(c[0, :, :, 0] > 128)
    assert abs(ink[0].mean() - 19.5) < 2 and abs(ink[1].mean() - 14.5) < 2
    assert c[1].shape == (40, 30, 3)  # no marker: the whole image, resized
