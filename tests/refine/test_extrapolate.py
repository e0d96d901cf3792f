"""Walking initial motion extrapolated past the end detections, and the refiner's end windows."""
import numpy as np

from keypose_flow.refine.initialize import InitSettings, interpolate_track
from keypose_flow.refine.windows import end_windows, track_windows


def _straight(extrapolate):
    frames = np.array([40, 70, 100])
    xy = np.stack([np.array([0.0, 1.2, 2.4]), np.zeros(3)], 1)   # 1.2 m per 30-frame cycle
    return frames, interpolate_track(frames, xy, np.zeros(3), np.zeros((3, 2)), np.zeros(3, int),
                                     np.array([0.0]), 150, periodic=True,
                                     settings=InitSettings(root_path="natural", extrapolate_cycles=extrapolate))


def test_extrapolation_continues_the_walk_one_cycle_each_way():
    frames, init = _straight(1.0)
    assert np.flatnonzero(init.valid)[[0, -1]].tolist() == [10, 130]
    np.testing.assert_allclose(init.root_xy[10], [-1.2, 0.0], atol=1e-6)   # 30 frames at 0.04 m/frame
    np.testing.assert_allclose(init.root_xy[130], [3.6, 0.0], atol=1e-6)
    np.testing.assert_allclose(init.phase[[10, 25, 115]], [0.0, 0.5, 0.5], atol=1e-9)
    assert np.all(np.diff(init.root_xy[10:131, 0]) > 0)                  # no kink or reversal at the ends
    assert not init.valid[:10].any() and not init.valid[131:].any()


def test_no_extrapolation_keeps_poses_between_the_detections():
    frames, init = _straight(0.0)
    assert np.flatnonzero(init.valid)[[0, -1]].tolist() == [40, 100]


def test_end_windows_follow_the_valid_frames():
    frames, init = _straight(1.0)
    assert end_windows(frames, init.valid) == ((10, 40), (100, 130))
    assert track_windows(frames, np.zeros(3), True) == [(40, 70), (70, 100)]
    short = np.zeros(150, bool)
    short[37:102] = True                                  # 3 frames before, 1 after: too short
    assert end_windows(frames, short) == (None, None)
    assert end_windows(frames, short, min_frames=4) == ((37, 40), None)
