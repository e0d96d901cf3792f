"""linker/golf_pair: one frame heading per swing (``one_stance``, :func:`keypose_flow.linking.golf.stance_heading`)."""
import numpy as np

from keypose_flow.linking import GolfParams, Track
from keypose_flow.linking.golf import stance_heading


def _track(heading_deg, key):
    k = len(key)
    return Track(hypothesis=np.arange(k), frame=np.arange(k) * 20, ground_xy=np.zeros((k, 2)),
                 heading=np.radians(np.asarray(heading_deg, float)), alpha=np.zeros((k, 5)),
                 key=np.asarray(key, int), rejected=np.zeros(k, bool))


def test_one_swing_shares_the_mean_of_its_keys_frame_headings():
    # stress g00: the address template snapped to the view 45° away from the top's and finish's
    tr = stance_heading(_track([30.2, -16.6, -20.6], [0, 1, 2]), first_key=0)
    mean = np.degrees(np.angle(np.exp(1j * np.radians([30.2, -16.6, -20.6])).sum()))
    np.testing.assert_allclose(np.degrees(tr.heading), [mean] * 3, atol=1e-9)
    assert abs(mean - (-2.4)) < 0.5
    np.testing.assert_array_equal(tr.frame, [0, 20, 40])         # only the heading changes


def test_the_mean_wraps_and_each_swing_has_its_own():
    # two swings: the first about 180° (keys at 170° and -170°), the second about 0°
    tr = stance_heading(_track([170.0, -170.0, 10.0, -10.0, 0.0], [0, 2, 0, 1, 2]), first_key=0)
    d = np.degrees(tr.heading)
    np.testing.assert_allclose(np.abs(d[:2]), [180.0, 180.0], atol=1e-9)
    np.testing.assert_allclose(d[2:], [0.0, 0.0, 0.0], atol=1e-9)


def test_a_single_key_is_unchanged_and_the_parameter_defaults_on():
    tr = _track([33.0], [0])
    assert stance_heading(tr, 0) is tr
    assert GolfParams().one_stance
