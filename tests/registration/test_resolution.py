"""Registration at the original resolution of a scene that source/video resized (keypose_flow.registration.resolution)."""
from pathlib import Path

import cv2
import numpy as np
import pytest

from keypose_flow.camera import apply_homography
from keypose_flow.registration import register_sequence
from keypose_flow.registration.resolution import (pixel_map, register_scene, scene_person_boxes, working_frames,
                                                  working_size)
from keypose_flow.registration.synthetic import planar_sequence

N = 40


@pytest.fixture(scope="module")
def seq():
    # a camera 3.5 m from the walker's path: she is ~150 px of the 240 (a big walker, as in stress w08)
    return planar_sequence(N, "straight", size=(320, 240), focal_px=350.0, rng=7, texture_res=0.03,
                           cam_distance=3.5)


def _scene(seq, folder: Path, s: float) -> dict:
    """The scene artefact source/video makes of the sequence's frames folder, resized by s."""
    folder.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(seq.frames):
        cv2.imwrite(str(folder / f"{i:04d}.png"), f)
    S = pixel_map(s)
    H0, W0 = seq.frames.shape[1:3]
    w, h = int(round(W0 * s)), int(round(H0 * s))
    frames = np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
                       for f in seq.frames])
    return {"frames": frames, "fps": 25.0, "width": w, "height": h, "K": S @ seq.K, "ref_frame": 0,
            "H_ground_ref": S @ seq.H_ground[0] / seq.H_ground[0, 2, 2], "static_camera": False, "name": "planar",
            "scale": float(s), "original_width": W0, "original_height": H0, "video_path": str(folder),
            "video_start": 0, "video_step": 1}


def _ground_error_m(H_scene: np.ndarray, seq, s: float) -> np.ndarray:
    """Ground error (T,) metres at the walker: her true image point back-projected by the estimate."""
    X = seq.walker_xy[:, None, :]
    uv = apply_homography(pixel_map(s) @ seq.H_ground, X)
    return np.linalg.norm(apply_homography(np.linalg.inv(H_scene), uv) - X, axis=-1)[:, 0]


def test_pixel_map_is_the_resize_of_pixel_centres():
    S = pixel_map(0.5)
    np.testing.assert_allclose(apply_homography(S, np.array([[0.5, 0.5], [1.5, 3.5]])), [[0.0, 0.0], [0.5, 1.5]])
    assert working_size(1280, 720, 640) == (640, 360)
    assert working_size(320, 240, 640) == (320, 240) and working_size(320, 240, 0) == (320, 240)


@pytest.mark.slow  # ~15 s: a 40-frame planar sequence registered three times
def test_scene_shrunk_by_0_3_registers_within_5_cm_of_the_truth(seq, tmp_path):
    """The regression of 761088f: a walker's scene shrunk by 0.3 (320x240 -> 96x72) registered on its own
    frames is far off; on the original frames (read again from video_path) it is within 5 cm at the walker,
    in the scene's pixels, and the pair homographies are the original ones conjugated by the resize."""
    s = 0.3
    scene = _scene(seq, tmp_path / "frames", s)
    boxes = [s * (b + 0.5) - 0.5 for b in seq.boxes]
    old, wf_old = register_scene(scene, boxes, resolution="scene")
    new, wf = register_scene(scene, boxes)
    assert wf_old.size == (96, 72) and wf.size == (320, 240) and wf.source == "original"
    e_old, e_new = _ground_error_m(old.H_ground, seq, s), _ground_error_m(new.H_ground, seq, s)
    assert new.valid.all() and e_new.max() < 0.05, e_new.max()
    assert e_old.mean() > 4 * e_new.mean() and e_old.max() > 0.05, (e_old.mean(), e_new.mean(), e_old.max())
    # the same chain as on the original frames (up to the round-off of K and H_ref mapped there and
    # back), handed out in the scene's pixels
    ref = register_sequence(seq.frames, seq.K, seq.H_ground[0], 0, boxes=seq.boxes)
    S = pixel_map(s)
    np.testing.assert_allclose(new.H_ground, S @ ref.H_ground / ref.H_ground[:, 2:3, 2:3], rtol=1e-3, atol=1e-3)
    P = S @ ref.H_pair @ np.linalg.inv(S)
    np.testing.assert_allclose(new.H_pair, P / P[:, 2:3, 2:3], rtol=1e-3, atol=1e-3)


def test_scale_one_is_the_scene_itself(seq, tmp_path):
    """A scene that was not resized is registered on its own frames, exactly as register_sequence does."""
    sub = planar_sequence(8, "straight", size=(160, 120), focal_px=175.0, rng=3, texture_res=0.06)
    scene = {"frames": sub.frames, "K": sub.K, "H_ground_ref": sub.H_ground[0], "ref_frame": 0, "scale": 1.0,
             "video_path": str(tmp_path / "gone.mp4")}
    res, wf = register_scene(scene, sub.boxes)
    ref = register_sequence(sub.frames, sub.K, sub.H_ground[0], 0, boxes=sub.boxes)
    assert wf.source == "scene" and np.allclose(wf.to_scene, np.eye(3))
    np.testing.assert_array_equal(res.H_ground, ref.H_ground)
    np.testing.assert_array_equal(res.valid, ref.valid)


def test_resized_scene_without_its_video_falls_back_to_its_frames(seq, tmp_path):
    scene = _scene(seq, tmp_path / "frames", 0.5)
    scene["video_path"] = str(tmp_path / "missing.avi")
    wf = working_frames(scene)
    assert wf.source == "scene" and wf.size == (160, 120) and "not on disk" in wf.message
    scene["video_path"] = str(tmp_path / "frames")
    wf = working_frames({**scene, "frames": scene["frames"][:-1]})   # a selection of the video (stop): fine
    assert wf.source == "original" and len(wf.frames) == N - 1
    longer = np.concatenate([scene["frames"], scene["frames"][-1:]])  # the video has fewer frames: refused
    wf = working_frames({**scene, "frames": longer})
    assert wf.source == "scene" and "gave" in wf.message


def test_working_frames_shrink_a_large_original(seq, tmp_path):
    scene = _scene(seq, tmp_path / "frames", 0.5)
    wf = working_frames(scene, max_side_px=160)
    assert wf.source == "original" and wf.size == (160, 120)
    # working pixels -> scene pixels: the two resizes are the same here (both 0.5)
    np.testing.assert_allclose(wf.to_scene, np.eye(3), atol=1e-12)


def test_person_boxes_join_the_hypotheses_and_the_track():
    T = 3
    scene = {"frames": np.zeros((T, 24, 32, 3), np.uint8), "scale": 0.5,
             "persons": {"boxes": np.array([[10.0, 4.0, 20.0, 40.0], [np.nan] * 4, [12.0, 4.0, 22.0, 40.0]])}}
    hyp = {"frame": np.array([0, 1]), "u": np.array([8.0, 9.0]), "v": np.array([20.0, 20.0]),
           "height_px": np.array([16.0, 16.0]), "score": np.array([1.0, 1.0])}
    b = scene_person_boxes(scene, hyp)
    assert [len(x) for x in b] == [2, 1, 1]
    np.testing.assert_allclose(b[0][1], 0.5 * (np.array([10.0, 4.0, 20.0, 40.0]) + 0.5) - 0.5)
    assert [len(x) for x in scene_person_boxes(scene, hyp, track=False)] == [1, 1, 0]
    assert scene_person_boxes({"frames": scene["frames"]}) is None


def test_stage_registers_the_original_frames_and_warns_when_they_are_gone(tmp_path):
    from keypose_flow.engine.stage import Context
    from keypose_flow_plugins.registration.homography_chain import HomographyChain

    sub = planar_sequence(8, "straight", size=(160, 120), focal_px=175.0, rng=3, texture_res=0.06)
    scene = _scene(sub, tmp_path / "frames", 0.5)
    st = HomographyChain()
    ctx = Context("registration")
    art = st.run({"scene": scene}, st.Params(), ctx)["registration"]
    assert "160x120 (original)" in art["message"] and art["H_ground"].shape == (8, 3, 3)
    assert "registration_resized" not in [d.code for d in ctx.diagnostics]
    e = _ground_error_m(art["H_ground"], sub, 0.5)
    assert e.max() < 0.05, e
    scene["video_path"] = str(tmp_path / "moved.mp4")
    ctx = Context("registration")
    art = st.run({"scene": scene}, st.Params(), ctx)["registration"]
    assert "80x60 (scene)" in art["message"] and "registration_resized" in [d.code for d in ctx.diagnostics]


def test_stage_default_registers_a_480_original_at_its_size():
    """The chain's pixel constants are working pixels: a 480x360 original is not shrunk by default (stress
    w12 drifted 0.42 m at 320x240, 0.16 m at its own size); larger ones are, to 480 px."""
    from keypose_flow_plugins.registration.homography_chain import Params

    m = Params().max_side_px
    assert working_size(480, 360, m) == (480, 360)
    assert max(working_size(1280, 720, m)) == 480
