"""Scene bundles: write -> read round trip, camera.yaml validation, clear errors."""
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at, normalize_homography
from keypose_flow.scenes.bundle import (BundleError, ground_homography_from_points, read_bundle,
                                        read_camera_yaml, write_bundle)


def _camera(T=5, W=64, H=48):
    K = intrinsics(60.0, W, H)
    R = np.empty((T, 3, 3))
    t = np.empty((T, 3))
    for i in range(T):
        R[i], t[i] = look_at([0.1 * i, -6.0, 2.0], [0.1 * i, 0.0, 0.8])
    return K, R, t


def _frames(T=5, W=64, H=48, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (T, H, W, 3), dtype=np.uint8)


def test_round_trip_with_groundtruth(tmp_path):
    K, R, t = _camera()
    F = _frames()
    Hg = normalize_homography(ground_homography(K, R, t))
    gp = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [0.0, 0.5]])
    ip = apply_homography(Hg[0], gp)
    gt = {"markers": np.random.default_rng(1).normal(size=(5, 15, 3)),
          "marker_names": np.array(["m%d" % i for i in range(15)]), "R": R, "t": t,
          "K": np.repeat(K[None], 5, 0), "H_ground": Hg, "key_frames": np.array([1, 3]),
          "key_names": np.array(["a", "b"]), "background": _frames(seed=2),
          "person_mask": _frames(seed=3)[..., 0] > 128, "activity": "walking", "trial": "07_03"}
    write_bundle(tmp_path / "b", F, 25.0, K, name="toy", static_camera=False, image_points=ip,
                 ground_points=gp, R=R, t=t, groundtruth=gt)
    s = read_bundle(tmp_path / "b")
    np.testing.assert_array_equal(s["frames"], F)
    assert s["fps"] == 25.0 and s["width"] == 64 and s["height"] == 48 and s["name"] == "toy"
    assert s["static_camera"] is False and s["ref_frame"] == 0
    np.testing.assert_allclose(s["K"], K)
    np.testing.assert_allclose(s["H_ground_ref"], Hg[0], rtol=1e-5, atol=1e-6)
    g = s["groundtruth"]
    for k in ("markers", "R", "t", "K", "H_ground", "key_frames", "background", "person_mask"):
        np.testing.assert_array_equal(g[k], gt[k])
    assert list(g["marker_names"]) == list(gt["marker_names"]) and g["activity"] == "walking"
    # frame selection slices the ground truth and maps the key frames
    s2 = read_bundle(tmp_path / "b", start=1, step=2)
    assert len(s2["frames"]) == 2 and s2["fps"] == 12.5
    np.testing.assert_array_equal(s2["groundtruth"]["markers"], gt["markers"][1::2])
    np.testing.assert_array_equal(s2["groundtruth"]["key_frames"], [0, 1])
    # the reference frame is left out: the extrinsics give frame 1's homography
    np.testing.assert_allclose(s2["H_ground_ref"], Hg[1], rtol=1e-6, atol=1e-6)
    # resize: the homography follows the pixels
    s3 = read_bundle(tmp_path / "b", scale=0.5)
    q = apply_homography(s3["H_ground_ref"], gp)
    np.testing.assert_allclose(q, (ip + 0.5) * 0.5 - 0.5, atol=1e-3)


def test_video_path_elsewhere_and_video_file(tmp_path):
    F = _frames(T=6)
    vid = tmp_path / "clips" / "clip.avi"
    vid.parent.mkdir()
    vw = cv2.VideoWriter(str(vid), cv2.VideoWriter_fourcc(*"FFV1"), 30.0, (64, 48))
    for f in F:
        vw.write(f)
    vw.release()
    b = tmp_path / "bundle"
    b.mkdir()
    (b / "camera.yaml").write_text(yaml.safe_dump({
        "video": "../clips/clip.avi", "focal_px": 80,
        "ground": {"ref_frame": 0, "points": [{"image": [10, 40], "ground": [-1, 0]},
                                                {"image": [54, 40], "ground": [1, 0]},
                                                {"image": [40, 25], "ground": [1, 3]},
                                                {"image": [24, 25], "ground": [-1, 3]}]}}))
    s = read_bundle(b)
    assert s["fps"] == pytest.approx(30.0) and s["frames"].shape == (6, 48, 64, 3)
    np.testing.assert_array_equal(s["frames"], F)           # FFV1 is lossless
    assert s["K"][0, 0] == 80 and "groundtruth" not in s and s["static_camera"] is True
    q = apply_homography(s["H_ground_ref"], np.array([[-1.0, 0], [1, 3]]))
    np.testing.assert_allclose(q, [[10, 40], [40, 25]], atol=1e-6)


def _yaml(tmp_path, doc, frames=True):
    b = tmp_path / "b"
    b.mkdir(exist_ok=True)
    if frames:
        (b / "frames").mkdir(exist_ok=True)
        for i, f in enumerate(_frames(T=2)):
            cv2.imwrite(str(b / "frames" / f"{i:06d}.png"), f)
    (b / "camera.yaml").write_text(yaml.safe_dump(doc))
    return b


QUAD = [{"image": [10, 40], "ground": [-1, 0]}, {"image": [54, 40], "ground": [1, 0]},
        {"image": [40, 25], "ground": [1, 3]}, {"image": [24, 25], "ground": [-1, 3]}]


def test_focal_guess_from_image_size(tmp_path):
    s = read_bundle(_yaml(tmp_path, {"fps": 25, "ground": {"points": QUAD}}))
    assert s["K"][0, 0] == 64 and s["K"][0, 2] == 31.5
    assert read_camera_yaml(tmp_path / "b").focal_guessed


@pytest.mark.parametrize("doc, match", [
    ({"fps": 25, "ground": {"points": QUAD}, "focal": 500}, "unknown key"),
    ({"fps": 25}, "needs 'ground'"),
    ({"fps": 25, "ground": {"points": QUAD[:3]}}, "at least four"),
    ({"fps": 25, "ground": {"points": [{"image": [10, 40], "ground": [0, 0]},
                                       {"image": [20, 40], "ground": [1, 0]},
                                       {"image": [30, 40], "ground": [2, 0]},
                                       {"image": [30, 20], "ground": [2, 3]}]}}, "degenerate"),
    ({"fps": 25, "ground": {"points": QUAD, "origin": 0}}, "unknown key"),
    ({"fps": 25, "K": [[1, 0], [0, 1]], "ground": {"points": QUAD}}, "shape"),
    ({"fps": 25, "width": 100, "ground": {"points": QUAD}}, "disagree"),
    ({"ground": {"points": QUAD}}, "fps is required"),
])
def test_bad_camera_yaml_is_a_clear_error(tmp_path, doc, match):
    with pytest.raises(BundleError, match=match):
        read_bundle(_yaml(tmp_path, doc))


def test_missing_empty_and_unreadable_videos(tmp_path):
    with pytest.raises(BundleError, match="not found"):
        read_bundle(tmp_path / "nowhere")
    b = _yaml(tmp_path, {"fps": 25, "video": "clip.mp4", "ground": {"points": QUAD}}, frames=False)
    with pytest.raises(BundleError, match="video not found"):
        read_bundle(b)
    (b / "clip.mp4").write_bytes(b"this is not a video")
    with pytest.raises(BundleError, match="cannot open|empty or unreadable"):
        read_bundle(b)
    (b / "empty").mkdir()
    with pytest.raises(BundleError, match="no images"):
        read_bundle(b, video=b / "empty")


def test_inconsistent_points_are_refused():
    gp = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    ip = np.array([[10, 10], [50, 10], [50, 50], [10, 50], [45, 12]], float)   # last point mistyped
    with pytest.raises(BundleError, match="residual"):
        ground_homography_from_points(ip, gp)
    H = ground_homography_from_points(ip[:4], gp[:4])
    np.testing.assert_allclose(apply_homography(H, gp[:4]), ip[:4], atol=1e-6)


def test_lens_distortion_is_undone_at_load(tmp_path):
    quad = [{"image": [10, 40], "ground": [-1, 0]}, {"image": [54, 40], "ground": [1, 0]},
            {"image": [40, 25], "ground": [1, 3]}, {"image": [24, 25], "ground": [-1, 3]}]
    plain = read_bundle(_yaml(tmp_path, {"fps": 25, "focal_px": 60, "ground": {"points": quad}}))
    zero = read_bundle(_yaml(tmp_path, {"fps": 25, "focal_px": 60, "distortion": [0, 0, 0, 0, 0],
                                        "ground": {"points": quad}}))
    np.testing.assert_array_equal(zero["frames"], plain["frames"])
    np.testing.assert_allclose(zero["H_ground_ref"], plain["H_ground_ref"], atol=1e-9)
    bent = read_bundle(_yaml(tmp_path, {"fps": 25, "focal_px": 60, "distortion": [-0.3, 0.05, 0, 0, 0],
                                        "ground": {"points": quad}}))
    assert (bent["frames"] != plain["frames"]).any()
    # the ground points are undistorted too: the homography maps the ground to undistorted pixels
    K = bent["K"]
    und = cv2.undistortPoints(np.array([[[10.0, 40.0]]]), K, np.array([-0.3, 0.05, 0, 0, 0]), P=K)[0, 0]
    np.testing.assert_allclose(apply_homography(bent["H_ground_ref"], np.array([[-1.0, 0.0]]))[0], und, atol=1e-6)


def test_lossless_avi_bundle(tmp_path):
    K, R, t = _camera()
    F = _frames()
    write_bundle(tmp_path / "v", F, 25.0, K, name="avi", static_camera=False, R=R, t=t, video_format="avi")
    s = read_bundle(tmp_path / "v")
    np.testing.assert_array_equal(s["frames"], F)
    assert (tmp_path / "v" / "video.avi").is_file() and s["fps"] == 25.0
