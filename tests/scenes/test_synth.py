"""Synthetic scenes: ground truth agrees with the pixels, sizes, determinism, the stages."""
import hashlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from keypose_flow.camera import Camera, ground_homography, normalize_homography
from keypose_flow.scenes.bundle import read_bundle
from keypose_flow.scenes.synth import SynthConfig, synthesize

CONTRACT = {"frames", "fps", "width", "height", "K", "ref_frame", "H_ground_ref", "static_camera", "name",
            "groundtruth"}
GT_CONTRACT = {"markers", "marker_names", "root_pos", "heading", "root", "key_frames", "key_names", "R",
               "t", "K", "H_ground", "background", "person_mask", "activity", "trial"}


@pytest.fixture(scope="module")
def walk(cmu_dir):
    return synthesize(SynthConfig(activity="walking", trial="07_03", mocap_dir=str(cmu_dir), n_frames=60,
                                  camera="handheld", path="circle", seed=5))


@pytest.fixture(scope="module")
def golf(cmu_dir):
    return synthesize(SynthConfig(activity="golf", trial="64_09", mocap_dir=str(cmu_dir), seed=2))


def _project(scene, i, X):
    gt = scene.groundtruth
    cam = Camera(gt["K"][i], gt["R"][i], gt["t"][i], scene.frames.shape[2], scene.frames.shape[1])
    return cam.project(X)


@pytest.mark.parametrize("which", ["walk", "golf"])
def test_projected_pelvis_lies_in_the_person_mask(which, request):
    scene = request.getfixturevalue(which)
    gt = scene.groundtruth
    rng = np.random.default_rng(0)
    frames = rng.choice(len(scene.frames), 12, replace=False)
    for i in frames:
        uv, z = _project(scene, i, gt["markers"][i, 0])
        assert z > 0
        u, v = np.round(uv).astype(int)
        assert gt["person_mask"][i, v, u], f"frame {i}: pelvis at ({u}, {v}) outside the mask"
    # and most of the 15 markers land on (or within 3 px of) the body
    near = cv2.dilate(gt["person_mask"][frames[0]].astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    uv, _ = _project(scene, frames[0], gt["markers"][frames[0]])
    u, v = np.round(uv).astype(int).T
    assert near[v, u].mean() >= 0.9


@pytest.mark.parametrize("which", ["walk", "golf"])
def test_sizes_cameras_and_contract(which, request):
    scene = request.getfixturevalue(which)
    art = scene.artefact()
    assert set(art) == CONTRACT and GT_CONTRACT <= set(art["groundtruth"])
    gt = art["groundtruth"]
    T = len(art["frames"])
    assert art["frames"].shape == (T, 240, 320, 3) and art["frames"].dtype == np.uint8
    assert gt["markers"].shape == (T, 15, 3) and gt["root"].shape == (T, 6)
    assert gt["background"].shape == art["frames"].shape and gt["person_mask"].shape == (T, 240, 320)
    h = gt["person_box"][:, 3] - gt["person_box"][:, 1]
    assert h.min() >= 60 and h.max() <= 120
    np.testing.assert_allclose(gt["H_ground"], normalize_homography(ground_homography(gt["K"], gt["R"], gt["t"])))
    np.testing.assert_allclose(art["H_ground_ref"], gt["H_ground"][art["ref_frame"]])
    # feet on the ground: the ankles' lowest height over the scene is a few centimetres
    ank = gt["markers"][:, [11, 14], 2]
    assert 0.0 < ank.min() < 0.15
    assert len(gt["key_frames"]) >= 1 and len(gt["key_names"]) == len(gt["key_frames"])


def test_walk_follows_the_circle_with_key_postures_once_per_cycle(walk):
    gt = walk.groundtruth
    r = np.linalg.norm(gt["root_pos"][:, :2], axis=1)
    assert np.abs(r - 5.0).max() < 0.25
    assert not walk.static_camera
    kf = gt["key_frames"]
    assert set(gt["key_names"]) == {"left_front"}
    if len(kf) >= 2:
        assert 20 <= np.diff(kf).min() <= 40          # one left-front posture per ~1.1 s cycle
    # the heading is tangent to the circle (CCW walk: heading = polar angle + 90 deg)
    ang = np.arctan2(gt["root_pos"][:, 1], gt["root_pos"][:, 0]) + np.pi / 2
    d = np.angle(np.exp(1j * (gt["heading"] - ang)))
    assert np.abs(np.median(d)) < np.deg2rad(15)


def test_golf_is_static_and_faces_the_camera(golf):
    assert golf.static_camera
    gt = golf.groundtruth
    assert list(gt["key_names"]) == ["address", "top", "finish"]
    assert np.all(np.diff(gt["key_frames"]) > 0)
    np.testing.assert_allclose(gt["R"], np.broadcast_to(gt["R"][0], gt["R"].shape))
    # the club is drawn and masked, but the person box is the body's alone
    grew = 0
    for i in range(0, len(golf.frames), 10):
        ys, xs = np.nonzero(gt["person_mask"][i])
        u0, v0, u1, v1 = gt["person_box"][i]
        assert xs.min() <= u0 and ys.min() <= v0 and xs.max() + 1 >= u1 and ys.max() + 1 >= v1
        grew += (xs.min() < u0) or (xs.max() + 1 > u1) or (ys.min() < v0) or (ys.max() + 1 > v1)
    assert grew >= 3
    C = -gt["R"][0].T @ gt["t"][0]
    to_cam = np.arctan2(C[1] - gt["root_pos"][0, 1], C[0] - gt["root_pos"][0, 0])
    assert abs(np.angle(np.exp(1j * (np.median(gt["heading"][:10]) - to_cam)))) < np.deg2rad(30)


def test_background_is_the_frame_without_the_person(cmu_dir):
    s = synthesize(SynthConfig(activity="golf", trial="64_08", mocap_dir=str(cmu_dir), n_frames=12,
                               noise=0, jpeg=0, blur=0, shadow=0, seed=4))
    gt = s.groundtruth
    for i in (0, 11):
        out = ~gt["person_mask"][i]
        np.testing.assert_array_equal(s.frames[i][out], gt["background"][i][out])
        assert (s.frames[i][~out] != gt["background"][i][~out]).any()


def _digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow  # ~5 s: two scenes rendered
def test_same_seed_same_bytes(cmu_dir, tmp_path):
    cfg = SynthConfig(activity="walking", trial="05_01", mocap_dir=str(cmu_dir), n_frames=10, path="s_curve",
                      camera="pan", seed=11)
    a = synthesize(cfg).write(tmp_path / "a")
    b = synthesize(cfg).write(tmp_path / "b")
    da, db = _digest(a), _digest(b)
    assert len(da) == 10 + 3 and da == db
    c = synthesize(SynthConfig(**{**cfg.__dict__, "seed": 12})).write(tmp_path / "c")
    assert _digest(c)["frames/000000.png"] != da["frames/000000.png"]


def test_written_bundle_reads_back_as_the_artefact(walk, tmp_path):
    walk.write(tmp_path / "w")
    s = read_bundle(tmp_path / "w")
    art = walk.artefact()
    np.testing.assert_array_equal(s["frames"], art["frames"])
    np.testing.assert_allclose(s["H_ground_ref"], art["H_ground_ref"], rtol=1e-7)
    np.testing.assert_allclose(s["K"], art["K"])
    for k in ("markers", "root", "heading", "key_frames", "person_mask", "background", "H_ground"):
        np.testing.assert_array_equal(s["groundtruth"][k], art["groundtruth"][k])
    assert s["static_camera"] == art["static_camera"] and s["fps"] == art["fps"]


def test_model_driver_needs_no_mocap(tmp_path):
    from keypose_flow.motion_model import SHIPPED_DIR
    if not (Path(SHIPPED_DIR) / "walking.h5").is_file():
        pytest.skip("the shipped walking motion model is not committed yet")
    s = synthesize(SynthConfig(activity="walking", driver="model", mocap_dir=str(tmp_path / "none"),
                               n_frames=40, seed=1))
    gt = s.groundtruth
    for i in (5, 20, 35):
        uv, _ = _project(s, i, gt["markers"][i, 0])
        u, v = np.round(uv).astype(int)
        assert gt["person_mask"][i, v, u]
    assert len(gt["key_frames"]) >= 1
    h = gt["person_box"][:, 3] - gt["person_box"][:, 1]
    assert 60 <= h.min() and h.max() <= 120


def test_true_homographies_align_the_rendered_ground(cmu_dir):
    import cv2
    s = synthesize(SynthConfig(activity="walking", trial="07_03", mocap_dir=str(cmu_dir), n_frames=12,
                               camera="handheld", noise=0, jpeg=0, blur=0, shadow=0, lighting=0,
                               motion_blur=0, seed=8))
    gt = s.groundtruth
    H, W = s.frames.shape[1:3]
    errs, base = [], []
    for t in range(0, 10, 3):
        Ht = gt["H_ground"][t + 2] @ np.linalg.inv(gt["H_ground"][t])     # frame t -> frame t + 2
        warped = cv2.warpPerspective(gt["background"][t], Ht, (W, H), flags=cv2.INTER_LINEAR)
        ref = gt["background"][t + 2]
        roi = (slice(2 * H // 3, H - 4), slice(4, W - 4))                  # near ground
        errs.append(np.median(np.abs(warped[roi].astype(float) - ref[roi])))
        base.append(np.median(np.abs(gt["background"][t][roi].astype(float) - ref[roi])))
    assert max(errs) < 6 and np.mean(errs) < 0.5 * np.mean(base)


def test_walking_key_postures_have_the_left_foot_in_front(walk):
    gt = walk.groundtruth
    m = gt["markers"]
    fwd = np.stack([np.cos(gt["heading"]), np.sin(gt["heading"])], axis=1)
    stride = np.sum((m[:, 11, :2] - m[:, 14, :2]) * fwd, axis=1)          # left ankle - right ankle
    kf = gt["key_frames"]
    assert len(kf) >= 1 and np.all(stride[kf] > 0.5 * stride.max())
