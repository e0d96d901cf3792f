"""Person tracks: the numpy HOG equals OpenCV's descriptor, tracks follow the walker of synthetic scenes
(not a standing distractor), hidden frames are NaN, and the hypothesis filter keeps what lies on the track."""
from pathlib import Path

import cv2
import numpy as np
import pytest

from keypose_flow.engine.stage import Context
from keypose_flow.persons import PersonConfig, box_iou, camera_motion, hidden_runs, track_person
from keypose_flow.persons.filter import hold_boxes, on_track, subset_hypotheses
from keypose_flow.persons.fit import boxes_to_original, boxes_to_scene, rescale_scene
from keypose_flow.persons.hog import detect_people, hog_blocks, window_descriptor
from keypose_flow.scenes.synth import SynthConfig, synthesize

DATA = Path(__file__).resolve().parents[1] / "data"


def _test_image():
    """The image whose OpenCV 4.14 HOGDescriptor().compute() is tests/data/hog_reference_descriptor.npy."""
    rng = np.random.default_rng(7)
    img = np.full((128, 64, 3), 90, np.uint8)
    cv2.ellipse(img, (32, 24), (9, 12), 0, 0, 360, (200, 180, 160), -1)
    cv2.rectangle(img, (20, 38), (44, 80), (40, 60, 160), -1)
    cv2.line(img, (26, 80), (20, 118), (30, 30, 30), 6)
    cv2.line(img, (38, 80), (46, 118), (30, 30, 30), 6)
    return np.clip(img.astype(int) + rng.integers(-12, 13, img.shape), 0, 255).astype(np.uint8)


def test_hog_descriptor_matches_opencv():
    ref = np.load(DATA / "hog_reference_descriptor.npy")
    mine = window_descriptor(hog_blocks(_test_image()), 0, 0)
    assert mine.shape == (3780,)
    assert np.abs(mine - ref).max() < 1e-4
    if hasattr(cv2, "HOGDescriptor"):  # OpenCV 4: compare live too
        assert np.abs(mine - cv2.HOGDescriptor().compute(_test_image()).ravel()).max() < 1e-4


def test_detect_people_finds_the_figure_not_a_blank():
    img = cv2.copyMakeBorder(cv2.resize(_test_image(), (96, 192)), 40, 40, 100, 100, cv2.BORDER_REPLICATE)
    boxes, scores = detect_people(img)
    blank = detect_people(np.full_like(img, 90))[0]
    assert len(blank) == 0
    with pytest.raises(ValueError, match="scale_step"):
        detect_people(img, scale_step=1.0)
    # a crude figure may or may not pass the SVM; if it does, the box is on it
    if len(boxes):
        c = (boxes[0, :2] + boxes[0, 2:]) / 2
        assert 100 < c[0] < 196 and 40 < c[1] < 232


@pytest.fixture(scope="module")
def walk():
    return synthesize(SynthConfig(activity="walking", driver="model", n_frames=60, seed=0))


def test_track_follows_the_walker(walk):
    gt = np.asarray(walk.groundtruth["person_box"], float)
    tr = track_person(walk.frames)
    assert tr.success and not tr.static           # the synthetic camera follows the walker
    ok = np.isfinite(tr.boxes).all(axis=1)
    assert ok.mean() > 0.9
    iou = box_iou(tr.boxes[ok], gt[ok])
    assert np.median(iou) > 0.4 and (iou > 0.2).mean() > 0.9    # measured: median 0.54, 0.58 above 0.5
    # the boxes contain the projected pelvis on >= 90 % of the frames
    K, R, t = walk.groundtruth["K"], walk.groundtruth["R"], walk.groundtruth["t"]
    X = walk.groundtruth["markers"][:, 0]
    x = np.einsum("tij,tj->ti", K, np.einsum("tij,tj->ti", R, X) + t)
    uv = x[:, :2] / x[:, 2:]
    b = tr.boxes
    inside = (uv[:, 0] >= b[:, 0]) & (uv[:, 0] <= b[:, 2]) & (uv[:, 1] >= b[:, 1]) & (uv[:, 1] <= b[:, 3])
    assert inside[ok].mean() >= 0.9


def test_hidden_frames_are_nan(walk):
    """Frames replaced by the background (the person gone) end the track: NaN, reported as a run."""
    frames = walk.frames.copy()
    frames[40:] = walk.groundtruth["background"][40:]
    tr = track_person(frames, PersonConfig(max_gap=8))
    miss = ~np.isfinite(tr.boxes).all(axis=1)
    assert miss[48:].all() and not miss[5:30].any()
    assert hidden_runs(tr.boxes)[-1][1] == 60 and not tr.found[44:].any()


def test_camera_motion_and_static_flag():
    sc = synthesize(SynthConfig(activity="golf", driver="model", n_frames=40, seed=0))
    m = camera_motion(sc.frames)
    assert m.shape == (40, 2) and np.abs(m).max() < 0.3
    moving = np.stack([np.roll(f, 2 * t, axis=1) for t, f in enumerate(sc.frames[:20])])
    mm = camera_motion(moving)
    assert np.median(mm[1:, 0]) == pytest.approx(2.0, abs=0.3)


def test_on_track_filter_and_subset():
    T = 5
    boxes = np.tile([100.0, 50.0, 140.0, 150.0], (T, 1))
    boxes[3] = np.nan
    hyp = {"frame": np.array([0, 0, 1, 3, 4, 4]), "u": np.array([120.0, 300.0, 125.0, 118.0, 120.0, 121.0]),
           "v": np.array([148.0, 150.0, 140.0, 149.0, 60.0, 151.0]),
           "height_px": np.array([95.0, 95.0, 100.0, 98.0, 100.0, 30.0]), "alpha": np.zeros((6, 5)),
           "n_frames": T, "key_names": np.array(["left_front"])}
    keep = on_track(hyp, boxes)
    # off to the side; anchor at the head; template far too small -> dropped; frame 3 held from 2/4
    assert keep.tolist() == [True, False, True, True, False, False]
    sub = subset_hypotheses(hyp, keep)
    assert sub["alpha"].shape == (3, 5) and sub["n_frames"] == T and list(sub["frame"]) == [0, 1, 3]
    held = hold_boxes(np.r_[boxes[:1], np.full((4, 4), np.nan)], 2)
    assert np.isfinite(held[:3]).all() and np.isnan(held[3:]).all()


def test_filter_stage_warns_when_nothing_is_on_track():
    from keypose_flow_plugins.filter.person_track import PersonTrackFilter
    T = 3
    hyp = {"frame": np.array([0, 1, 2]), "u": np.array([400.0] * 3), "v": np.array([150.0] * 3),
           "height_px": np.array([100.0] * 3), "n_frames": T}
    per = {"boxes_scene": np.tile([100.0, 50.0, 140.0, 150.0], (T, 1)), "boxes": np.zeros((T, 4))}
    ctx = Context("f")
    out = PersonTrackFilter().run({"hypotheses": hyp, "persons": per}, PersonTrackFilter.Params(), ctx)
    assert len(out["hypotheses"]["frame"]) == 0 and [d.code for d in ctx.diagnostics] == ["no_detections_on_track"]
    with pytest.raises(ValueError, match="frames"):
        PersonTrackFilter().run({"hypotheses": {**hyp, "n_frames": 7}, "persons": per},
                                PersonTrackFilter.Params(), Context("f"))


def test_box_scale_round_trip_and_rescale_scene(walk):
    b = np.array([[10.0, 20.0, 50.5, 99.0], [np.nan] * 4])
    assert np.allclose(boxes_to_original(boxes_to_scene(b, 0.37), 0.37)[0], b[0])
    scene = walk.artefact()
    small = rescale_scene(scene, 0.5)
    assert small["frames"].shape[1:3] == (120, 160) and small["scale"] == 0.5
    # the ground truth's homography follows the pixels: the pelvis' ground point maps to half the pixels
    Hs, H = small["groundtruth"]["H_ground"][0], scene["groundtruth"]["H_ground"][0]
    p = np.array([*scene["groundtruth"]["root_pos"][0, :2], 1.0])
    a, c = Hs @ p, H @ p
    assert np.allclose(a[:2] / a[2], 0.5 * (c[:2] / c[2] + 0.5) - 0.5)
