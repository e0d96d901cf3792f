"""The chamfer detector searches within the person track, at the scale her box implies (issue 16)."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.detect.chamfer import padding_for, prepare_frame
from keypose_flow.detect.detector import DetectorConfig, detect, search_regions, window_planes
from keypose_flow.detect.templates import BankConfig, build_bank
from keypose_flow.motion_model import load_shipped
from keypose_flow.scenes.synth import SynthConfig, synthesize


@pytest.fixture(scope="module")
def walk():
    scene = synthesize(SynthConfig(activity="walking", driver="model", n_frames=8, seed=3, n_distractors=3))
    model = load_shipped("walking")
    bank = build_bank(model, standard_body(), BankConfig(keys=["left_front"], views="six"), 0)
    boxes = np.asarray(scene.groundtruth["person_box"], float)
    return scene.frames, bank, boxes


def test_window_of_the_whole_frame_is_prepare_frame():
    rng = np.random.default_rng(0)
    D = rng.uniform(0, 12, (8, 37, 53)).astype(np.float32)
    pad = (9, 14, 7, 11)
    a = prepare_frame(D, pad, 12.0, 4)
    b = window_planes(D, (0, 0, 53, 37), pad, 12.0, 4)
    assert np.array_equal(a.padded, b.padded) and a.origin == b.origin and a.image_shape == b.image_shape
    assert all(np.array_equal(p, q) for p, q in zip(a.planes, b.planes))
    # the whole frame sits at the padding's offset, tau everywhere around it
    np.testing.assert_array_equal(a.padded[:, 9:9 + 37, 7:7 + 53], D)
    rim = np.ones(a.padded.shape[1:], bool)
    rim[9:9 + 37, 7:7 + 53] = False
    assert np.all(a.padded[:, rim] == 12.0)
    np.testing.assert_array_equal(a.planes[1], a.padded[0, 0::4, 1::4])     # plane (b, py, px) = (0, 0, 1)
    # an inner window looks up the frame's own values around it, tau only outside the frame
    w = window_planes(D, (20, 8, 32, 20), pad, 12.0, 4)
    oy, ox = w.origin
    np.testing.assert_array_equal(w.padded[:, oy - 8:oy + 12, ox - 7:ox + 12], D[:, 0:20, 13:32])
    assert np.all(w.padded[:, :oy - 8] == 12.0)  # rows above the frame


def test_regions_follow_the_box_and_its_scale(walk):
    frames, bank, boxes = walk
    cfg = DetectorConfig()
    b = boxes.copy()
    b[3] = np.nan                               # one frame lost: held from a neighbour
    b[5:] = np.nan
    cfg_hold = DetectorConfig(track_hold=1)
    win, tsets = search_regions(b, bank, cfg_hold, frames.shape[1:3])
    assert win[3].any() and len(tsets[3])          # held from frame 2 or 4
    assert win[5].any() and not win[6].any() and not win[7].any()   # frame 5 held, 6 and 7 not searched
    assert len(tsets[6]) == 0
    sil = bank.bbox[:, 3] - bank.bbox[:, 1]
    win, tsets = search_regions(boxes, bank, cfg, frames.shape[1:3])
    for t in range(len(boxes)):
        h = boxes[t, 3] - boxes[t, 1]
        r = sil[tsets[t]] / h
        assert np.all((r > 0.7 * cfg.track_height_lo) & (r < 1.3 * cfg.track_height_hi))
        assert len(np.unique(bank.scale[tsets[t]])) < len(np.unique(bank.scale))
        x0, y0, x1, y1 = win[t]
        assert x0 % cfg.stride == 0 and y0 % cfg.stride == 0
        assert x0 <= boxes[t, 0] and x1 >= boxes[t, 2] and y0 <= boxes[t, 3] <= y1 and y0 > boxes[t, 1]


def test_detections_stay_on_the_track_and_score_as_in_the_whole_frame(walk):
    frames, bank, boxes = walk
    cfg = DetectorConfig(temporal_window=0, top_k=30, per_location=0)
    full = detect(frames, bank, cfg)
    inside = detect(frames, bank, cfg, boxes=boxes)
    win, tsets = search_regions(boxes, bank, cfg, frames.shape[1:3])
    assert len(inside["frame"]) > 0
    for i in range(len(inside["frame"])):
        t = inside["frame"][i]
        x0, y0, x1, y1 = win[t]
        assert x0 <= inside["u"][i] < x1 and y0 <= inside["v"][i] < y1
        assert inside["template"][i] in tsets[t]
    # the whole-frame search also fires away from the person (distractors, clutter) ...
    off = [i for i in range(len(full["frame"]))
           if not (win[full["frame"][i], 0] <= full["u"][i] < win[full["frame"][i], 2]
                   and win[full["frame"][i], 1] <= full["v"][i] < win[full["frame"][i], 3])]
    assert off
    # ... and a whole-frame hypothesis well inside the window, at an admissible scale, is found with
    # the same distance (the window looks up the whole frame's distance images)
    same = 0
    for i in range(len(full["frame"])):
        t, u, v, k = full["frame"][i], full["u"][i], full["v"][i], full["template"][i]
        x0, y0, x1, y1 = win[t]
        if not (x0 + 8 <= u < x1 - 8 and y0 + 8 <= v < y1 - 8 and k in tsets[t]):
            continue
        m = (inside["frame"] == t) & (inside["template"] == k) & (inside["u"] == u) & (inside["v"] == v)
        if m.any():
            np.testing.assert_allclose(inside["distance"][m][0], full["distance"][i], rtol=1e-9)
            same += 1
    assert same >= 3
    # the best response per frame is on the person: its anchor near her feet
    for t in np.unique(inside["frame"]):
        j = np.flatnonzero(inside["frame"] == t)[np.argmax(inside["score"][inside["frame"] == t])]
        h = boxes[t, 3] - boxes[t, 1]
        assert abs(inside["v"][j] - boxes[t, 3]) < 0.35 * h


def test_boxes_elsewhere_move_the_search(walk):
    """With a track on the empty left of the frame, nothing is reported on the walker."""
    frames, bank, boxes = walk
    fake = boxes.copy()
    w = boxes[:, 2] - boxes[:, 0]
    fake[:, 0], fake[:, 2] = 2.0, 2.0 + w
    cfg = DetectorConfig()
    inside = detect(frames, bank, cfg, boxes=fake)
    if len(inside["u"]):
        assert np.all(inside["u"] < fake[inside["frame"], 2] + cfg.track_margin_u * w[inside["frame"]] + 1)
    with pytest.raises(ValueError, match=r"\(T, 4\)"):
        detect(frames, bank, cfg, boxes=boxes[:3])
    # no box at all: the whole frame, as without a track
    none = detect(frames, bank, cfg, boxes=np.full_like(boxes, np.nan))
    full = detect(frames, bank, cfg)
    np.testing.assert_array_equal(none["u"], full["u"])
