"""The searches around the target person keep the detection *nearest* her predicted box, not the
strongest one (2026-12-18c, stress w26: a person standing further back, 0.3 heights to the side of the
walker, scored 2.4 against her 0.7; the track took her and followed her for 60 frames), and accept
nothing farther than ``roi_max_offset`` of the window height from the prediction; past the sightings a
detection that does not articulate (a standing person) is no sighting of the walker."""
import numpy as np
import pytest

from keypose_flow.persons import tracks as tracks_mod
from keypose_flow.persons.tracks import PersonConfig, _roi_search


def _fake_detections(monkeypatch, boxes, scores):
    """``_detect_scaled`` returns the given HOG windows (pixels of the crop it is handed)."""
    calls = {}

    def fake(img, s, cfg, min_h=0.0, max_h=np.inf):
        calls["shape"] = img.shape
        return np.asarray(boxes, float), np.asarray(scores, float)
    monkeypatch.setattr(tracks_mod, "_detect_scaled", fake)
    return calls


def _crop_origin(pb, W=320, H=240):
    h, w = pb[3] - pb[1], pb[2] - pb[0]
    cu, cv = (pb[0] + pb[2]) / 2, (pb[1] + pb[3]) / 2
    return int(max(0, cu - 1.1 * w - 8)), int(max(0, cv - 0.75 * h - 8))


def test_the_nearest_detection_wins_over_a_stronger_one_beside_her(monkeypatch):
    frame = np.zeros((240, 320, 3), np.uint8)
    pb = np.array([130.0, 40.0, 170.0, 120.0])          # predicted HOG window, 80 px high, centre u 150
    u0, v0 = _crop_origin(pb)
    her = np.array([132.0, 42.0, 172.0, 122.0]) - [u0, v0, u0, v0]      # 2 px off, weak
    other = np.array([150.0, 30.0, 186.0, 102.0]) - [u0, v0, u0, v0]    # 18 px aside and higher, strong
    _fake_detections(monkeypatch, [other, her], [2.4, 0.7])
    hit = _roi_search(frame, pb, PersonConfig())
    assert hit is not None
    np.testing.assert_allclose(hit[0], her + [u0, v0, u0, v0])
    assert hit[1] == pytest.approx(0.7)


def test_nothing_beyond_the_offset_gate(monkeypatch):
    frame = np.zeros((240, 320, 3), np.uint8)
    pb = np.array([130.0, 40.0, 170.0, 120.0])
    u0, v0 = _crop_origin(pb)
    far = np.array([165.0, 40.0, 205.0, 120.0]) - [u0, v0, u0, v0]      # 35 px = 0.44 heights aside
    _fake_detections(monkeypatch, [far], [2.0])
    assert _roi_search(frame, pb, PersonConfig()) is not None            # within the default half height
    assert _roi_search(frame, pb, PersonConfig(roi_max_offset=0.3)) is None
