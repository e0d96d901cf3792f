"""linking.golf.time_top: the swing's top moves to (or is added at) the image's top."""
import numpy as np

from keypose_flow.linking.common import Track
from keypose_flow.linking.golf import GolfParams, time_top


def _hyp():
    # hypotheses: 0 address@10, 1 top@30, 2 finish@70, 3 top@45 (stronger, near the image's top 47)
    return {"frame": np.array([10, 30, 70, 45]), "score": np.array([1.0, 0.8, 1.0, 0.9]),
            "key": np.array([0, 1, 2, 1]), "alpha": np.arange(8.0).reshape(4, 2)}


def _track(sel):
    hyp = _hyp()
    xy = np.zeros((4, 2))
    return Track.from_selection(np.array(sel), np.zeros(len(sel)), hyp, xy, 1.0), hyp, xy


def test_a_retained_top_moves_to_the_image_top():
    tr, hyp, xy = _track([0, 1, 2])
    out = time_top(tr, hyp, xy, np.zeros(4), 47, 1, 25.0)
    np.testing.assert_array_equal(out.frame, [10, 47, 70])
    np.testing.assert_array_equal(out.hypothesis, [0, 1, 2])        # the same detection, re-timed


def test_a_missing_top_is_added_from_the_nearest_top_hypothesis_or_the_address():
    tr, hyp, xy = _track([0, 2])
    out = time_top(tr, hyp, xy, np.zeros(4), 47, 1, 25.0)
    np.testing.assert_array_equal(out.frame, [10, 47, 70])
    np.testing.assert_array_equal(out.key, [0, 1, 2])
    assert out.hypothesis[1] == 3 and np.allclose(out.alpha[1], hyp["alpha"][3]) and not out.rejected[3]
    far = time_top(tr, hyp, xy, np.zeros(4), 60, 1, 25.0, GolfParams(top_window=0.2))   # 15 frames from 45
    assert far.hypothesis[1] == 0 and np.allclose(far.alpha[1], hyp["alpha"][0])
    # facing elsewhere: not that hypothesis either
    hd = np.array([0.0, 0.0, 0.0, 2.0])
    assert time_top(tr, hyp, xy, hd, 47, 1, 25.0).hypothesis[1] == 0


def test_nothing_changes_outside_a_swing_or_on_a_key_frame():
    tr, hyp, xy = _track([0, 2])
    for t in (5, 80, 10, 70):
        out = time_top(tr, hyp, xy, np.zeros(4), t, 1, 25.0)
        np.testing.assert_array_equal(out.frame, tr.frame)
