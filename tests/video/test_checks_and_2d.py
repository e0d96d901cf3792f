"""check/sanity findings on constructed cases, and poses_2d.csv in the original video's pixels."""
import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.engine.stage import Context
from keypose_flow.export.poses2d import poses_2d_table, project_markers
from keypose_flow.mocap import MARKER_NAMES
from keypose_flow.persons.fit import scale_matrix
from keypose_flow.persons.sanity import SanityConfig, check_poses, frame_runs

T = 40


def _uv_person(T, top=100.0, feet=190.0, u=160.0):
    uv = np.zeros((T, 15, 2))
    uv[..., 0] = u
    uv[..., 1] = np.linspace(top, feet, 15)
    uv[:, 2, 1] = top                     # head
    uv[:, 11, 1] = uv[:, 14, 1] = feet    # ankles
    return uv


def test_a_consistent_pose_raises_nothing():
    boxes = np.tile([140.0, 95.0, 180.0, 192.0], (T, 1))
    valid, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, image_support=np.full(T, 0.4))
    assert valid.all() and f == []


def test_hidden_frames_become_not_valid_and_are_named():
    boxes = np.tile([140.0, 95.0, 180.0, 192.0], (T, 1))
    boxes[25:] = np.nan
    valid, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, cfg=SanityConfig(hold_frames=5))
    assert valid[:30].all() and not valid[30:].any()      # frames 25-29 held from 24
    (h,) = [x for x in f if x.code == "person_hidden"]
    assert h.details["runs"] == [[30, 39]]
    assert frame_runs(~valid) == [(30, 39)]


def test_stature_ground_support_far_and_frontal():
    boxes = np.tile([140.0, 95.0, 180.0, 192.0], (T, 1))
    small = _uv_person(T, top=150.0, feet=190.0)          # half the box height: depth off
    _, f = check_poses(np.ones(T, bool), small, boxes)
    assert [x.code for x in f] == ["stature_mismatch"]
    high = _uv_person(T, top=60.0, feet=150.0)            # right size, standing 42 px too high
    _, f = check_poses(np.ones(T, bool), high, boxes)
    assert [x.code for x in f] == ["ground_position_mismatch"]
    _, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, image_support=np.full(T, 0.03))
    assert [x.code for x in f] == ["low_image_support"]
    _, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, det_frame=np.array([5, 20]),
                       det_uv=np.array([[160.0, 190.0], [400.0, 190.0]]))
    assert [x.code for x in f] == ["detections_far_from_person"] and f[0].details["frames"] == [20]
    # walking straight at the camera (along the line of sight) vs across it
    t = np.arange(T) / 25.0
    towards = np.c_[np.zeros(T), 10 - 1.3 * t]
    across = np.c_[1.3 * t - 2, np.full(T, 6.0)]
    cam = np.zeros((T, 2))
    _, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, root_xy=towards, camera_xy=cam)
    assert [x.code for x in f] == ["near_frontal_walk"]
    _, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, root_xy=across, camera_xy=cam)
    assert f == []
    _, f = check_poses(np.ones(T, bool), _uv_person(T), boxes, root_xy=towards, camera_xy=cam, walking=False)
    assert f == []


def test_poses_2d_in_original_pixels_and_the_export():
    from keypose_flow_plugins.export.poses_2d import Poses2DExport
    W, H = 640, 360
    K = intrinsics(500.0, W, H)
    R, tt = look_at(np.array([0.0, -6.0, 1.6]), np.array([0.0, 0.0, 1.0]))
    cam = Camera(K, R, tt, W, H)
    rng = np.random.default_rng(0)
    mk = rng.normal([0, 0, 1.0], 0.3, (T, 15, 3))
    uv_true, _ = cam.project(mk.reshape(-1, 3))
    uv_true = uv_true.reshape(T, 15, 2)
    s = 0.4
    S = scale_matrix(s)
    Hs = S @ cam.ground_homography()
    Ks = S @ K
    uv, depth = project_markers(mk, Ks, np.broadcast_to(Hs, (T, 3, 3)), scale=s)
    assert np.allclose(uv, uv_true, atol=1e-6) and (depth > 0).all()
    valid = np.ones(T, bool)
    valid[3] = False
    cols, rows = poses_2d_table(uv, valid, MARKER_NAMES)
    assert cols[:4] == ["frame", "valid", "pelvis_u", "pelvis_v"] and len(cols) == 32
    assert np.isnan(rows[3, 2:]).all() and rows[4, 2] == pytest.approx(uv_true[4, 0, 0])
    scene = {"K": Ks, "H_ground_ref": Hs, "static_camera": True, "scale": s, "fps": 25.0}
    poses = {"markers": mk, "valid": valid}
    out = Poses2DExport().run({"poses": poses, "scene": scene}, Poses2DExport.Params(), Context("p2d"))["csv"]
    text = bytes(out["bytes"]).decode()
    lines = text.splitlines()
    assert lines[0].split(",") == cols and lines[4].startswith("3,0,,")
    assert float(lines[5].split(",")[2]) == pytest.approx(uv_true[4, 0, 0], abs=0.01)
    with pytest.raises(ValueError, match="registration"):
        Poses2DExport().run({"poses": poses, "scene": {**scene, "static_camera": False}},
                            Poses2DExport.Params(), Context("p2d"))


def test_hold_ends_fills_the_golf_stand_and_finish():
    from keypose_flow.persons.sanity import hold_ends
    valid = np.zeros(10, bool)
    valid[3:7] = True
    poses = {"valid": valid, "markers": np.arange(10.0)[:, None, None] * np.ones((10, 15, 3)),
             "image_support": np.full(10, 0.5), "n_evals": 7}
    seen = np.ones(10, bool)
    seen[9] = False
    out, held = hold_ends(poses, seen)
    assert held.tolist() == [True, True, True, False, False, False, False, True, True, False]
    assert out["valid"].tolist() == (valid | held).tolist()
    assert out["markers"][0, 0, 0] == 3 and out["markers"][8, 0, 0] == 6 and out["markers"][9, 0, 0] == 9
    assert np.isnan(out["image_support"][0]) and out["n_evals"] == 7 and poses["markers"][0, 0, 0] == 0


def test_overlay_is_drawn_on_the_original_frames(tmp_path):
    """A scene source/video resized (scale 0.4) gets its overlay on the original 640x360 frames, the
    skeleton where the original camera projects it."""
    import cv2

    from keypose_flow.export.images import decode_mp4, encode_mp4
    from keypose_flow_plugins.export.overlay import OverlayExport
    W, H, n = 640, 360, 6
    K = intrinsics(500.0, W, H)
    R, tt = look_at(np.array([0.0, -6.0, 1.6]), np.array([0.0, 0.0, 1.0]))
    cam = Camera(K, R, tt, W, H)
    grey = np.full((n + 2, H, W, 3), 90, np.uint8)      # two frames before `start`
    video = tmp_path / "clip.mp4"
    encode_mp4(grey, 25.0, video)
    s = 0.4
    S = scale_matrix(s)
    small = np.stack([cv2.resize(f, (int(W * s), int(H * s)), interpolation=cv2.INTER_AREA) for f in grey[2:]])
    mk = np.zeros((n, 15, 3))
    mk[..., 0] = 1.0                                     # every marker at one point: a dot
    mk[..., 2] = 1.0
    uv, _ = cam.project(mk[0, :1])
    u, v = float(uv[0, 0]), float(uv[0, 1])
    scene = {"frames": small, "K": S @ K, "H_ground_ref": S @ cam.ground_homography(), "static_camera": True,
             "scale": s, "fps": 25.0, "video_path": str(video), "video_start": 2, "video_step": 1}
    poses = {"markers": mk, "valid": np.ones(n, bool)}
    P = OverlayExport.Params(draw_groundtruth=False, out_dir=str(tmp_path / "out"))
    art = OverlayExport().run({"poses": poses, "scene": scene}, P, Context("ov"))["video"]
    assert (art["width"], art["height"], art["n_frames"]) == (W, H, n)
    frames = decode_mp4(tmp_path / "out" / "overlay.mp4")
    assert frames.shape == (n, H, W, 3)
    dot = frames[:, int(round(v)) - 2:int(round(v)) + 3, int(round(u)) - 2:int(round(u)) + 3].astype(int)
    assert np.abs(dot - 90).max() > 60                 # the skeleton's joint, in original pixels
    far = frames[:, int(v) + 40:int(v) + 60, int(u) + 40:int(u) + 60].astype(int)
    assert np.abs(far - 90).max() < 25
    # original: false (or the video gone) draws on the resized frames
    art = OverlayExport().run({"poses": poses, "scene": scene}, OverlayExport.Params(
        draw_groundtruth=False, original=False), Context("ov"))["video"]
    assert (art["width"], art["height"]) == (int(W * s), int(H * s))
    video.unlink()
    art = OverlayExport().run({"poses": poses, "scene": scene}, P, Context("ov"))["video"]
    assert (art["width"], art["height"]) == (int(W * s), int(H * s))


def test_weak_image_support_only_where_the_body_does_not_stand_out(monkeypatch):
    """walking_park's support: median 0.56, a dip to 0.24-0.37 on a good fit (frames 7-19, the path's
    colour behind her) and to 0.06-0.21 behind the trunk (91-98): only the trunk is reported."""
    from keypose_flow.refine import diagnostics as dg
    s = np.full(120, 0.56)
    s[7:20] = np.linspace(0.24, 0.37, 13)
    s[91:99] = [0.14, 0.08, 0.06, 0.11, 0.14, 0.15, 0.2, 0.21]
    monkeypatch.setattr(dg, "person_masks", lambda *a, **k: None)
    monkeypatch.setattr(dg, "foreground_support", lambda *a, **k: s)
    frames = np.zeros((120, 4, 4, 3), np.uint8)
    # the run rule alone (the seen-background rule needs real masks: tests/video/test_seen_background.py)
    sup, f = dg.image_support(frames, frames, None, np.ones(120, bool), None, None,
                              dg.DiagnosticSettings(support_seen=False))
    assert [x.code for x in f] == ["weak_image_support"] and f[0].details["frames"] == [[91, 98]]
    # without the absolute 'good' level the good fit's dip is reported too (the false warning of #16)
    _, f = dg.image_support(frames, frames, None, np.ones(120, bool), None, None,
                            dg.DiagnosticSettings(support_good=1.0, support_seen=False))
    assert f[0].details["frames"][0][0] < 20


def test_contact_sheet_is_drawn_on_the_original_frames(tmp_path):
    """The contact sheet of a resized scene reads only its chosen frames of the original video (grey 90
    here; the scene's own frames are black) and draws the skeleton with the original camera."""
    import cv2

    from keypose_flow.export.images import encode_mp4
    from keypose_flow_plugins.export.contact_sheet import ContactSheetExport
    W, H, n = 640, 360, 6
    K = intrinsics(500.0, W, H)
    R, tt = look_at(np.array([0.0, -6.0, 1.6]), np.array([0.0, 0.0, 1.0]))
    cam = Camera(K, R, tt, W, H)
    video = tmp_path / "clip.mp4"
    encode_mp4(np.full((n, H, W, 3), 90, np.uint8), 25.0, video)
    s = 0.4
    S = scale_matrix(s)
    mk = np.zeros((n, 15, 3))
    mk[..., 2] = np.linspace(0.0, 1.7, 15)             # a vertical line of markers
    scene = {"frames": np.zeros((n, int(H * s), int(W * s), 3), np.uint8), "K": S @ K,
             "H_ground_ref": S @ cam.ground_homography(), "static_camera": True, "scale": s, "fps": 25.0,
             "video_path": str(video), "video_start": 0, "video_step": 1}
    poses = {"markers": mk, "valid": np.ones(n, bool)}

    def sheet(**kw):
        P = ContactSheetExport.Params(n_frames=3, cols=3, thumb_width=160, **kw)
        png = ContactSheetExport().run({"poses": poses, "scene": scene}, P, Context("cs"))["image"]["bytes"]
        return cv2.imdecode(np.frombuffer(bytes(png), np.uint8), cv2.IMREAD_COLOR)

    orig = sheet()
    assert abs(int(np.median(orig[20:80, 5:40])) - 90) < 10        # the original's grey, not the scene's black
    small = sheet(original=False)
    assert int(np.median(small[20:80, 5:40])) < 10
    crop = sheet(crop=True)
    assert crop.shape[0] > orig.shape[0]                            # portrait crops around the person
    video.unlink()                                                  # the video gone: the scene's frames
    assert int(np.median(sheet()[20:80, 5:40])) < 10
