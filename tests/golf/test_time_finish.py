"""The finish from the image: the hands' stop after the impact (detect.shaft.finish_from_motion) and the
linked finish moved there (linking.golf.time_finish)."""
import numpy as np

from keypose_flow.detect.shaft import finish_from_motion
from keypose_flow.linking.common import Track
from keypose_flow.linking.golf import GolfParams, time_finish


def _follow_through(stop=80, settle=92, T=130):
    """Upper-body motion: the impact's peak at 60, the follow-through slowing to the hands' stop at
    ``stop``, a small residue (hips, trailing foot) until ``settle``, then still."""
    m = np.full(T, 0.002)
    m[55:61] = np.linspace(0.3, 1.0, 6)
    m[61:stop] = np.linspace(1.0, 0.02, stop - 61)
    m[stop:settle] = 0.02
    return m


def test_the_finish_is_where_the_hands_stop_not_where_the_body_settles():
    m = _follow_through()
    # the linker's held finish starts where everything is still (92); the mocap's finish, the hands'
    # slowest frame, is at their stop (80): the image's finish is within 2 frames of it
    f = finish_from_motion(m, 60, 25.0)
    assert 77 <= f <= 82, f
    # a hold the hands keep for the whole window: its first frame, not a noisy frame inside it
    rng = np.random.default_rng(0)
    noisy = _follow_through(settle=81) + rng.uniform(0, 0.003, 130)
    assert 78 <= finish_from_motion(noisy, 60, 25.0) <= 83
    # the clip ends right after the impact: nothing to say
    assert finish_from_motion(m[:64], 60, 25.0) is None


def _track(frames):
    n = len(frames)
    hyp = {"frame": np.asarray(frames), "score": np.ones(n), "key": np.array([0, 1, 2][:n]),
           "alpha": np.zeros((n, 2))}
    return Track.from_selection(np.arange(n), np.zeros(n), hyp, np.zeros((n, 2)), 1.0)


def test_time_finish_moves_the_finish_within_its_window_only():
    tr = _track([30, 51, 92])
    out = time_finish(tr, 80, 2, 25.0)
    np.testing.assert_array_equal(out.frame, [30, 51, 80])
    np.testing.assert_array_equal(out.hypothesis, tr.hypothesis)      # the same detection, re-timed
    assert "finish timed by the image" in out.message
    # farther than finish_window seconds: kept
    np.testing.assert_array_equal(time_finish(tr, 60, 2, 25.0, GolfParams(finish_window=0.4)).frame, tr.frame)
    # not after the top: kept
    np.testing.assert_array_equal(time_finish(tr, 50, 2, 25.0).frame, tr.frame)
    # no finish retained: kept
    np.testing.assert_array_equal(time_finish(_track([30, 51]), 80, 2, 25.0).frame, [30, 51])
