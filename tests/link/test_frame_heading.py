"""Linkers work in the model frame heading and hand both headings on (docs/ARCHITECTURE.md, track)."""
import numpy as np

from keypose_flow_plugins.linker.ports import finish, key_offsets


def test_track_keeps_hip_heading_and_frame_heading():
    hyp = {"key_names": np.array(["address", "top", "finish"]),
           "key_heading_offset": np.radians([0.0, -46.0, 95.0])}
    # a golfer standing still: one frame heading for the whole swing
    track = {"frame": np.array([10, 40, 70]), "key": np.array([0, 1, 2]),
             "heading": np.radians([30.0, 30.0, 30.0])}
    out = finish(track, hyp)
    np.testing.assert_allclose(np.degrees(out["frame_heading"]), 30.0)
    np.testing.assert_allclose(np.degrees(out["heading"]), [30.0, -16.0, 125.0])
    assert track["heading"] is not out["heading"]  # the input is not modified


def test_offsets_default_to_zero_and_nan_is_zero():
    assert np.all(key_offsets({"key_names": np.array(["left_front"])}) == 0.0)
    off = key_offsets({"key_names": np.array(["a", "b"]), "key_heading_offset": np.array([np.nan, 0.5])})
    np.testing.assert_allclose(off, [0.0, 0.5])
