"""Linking HOG detections into tracks: a walker crossing a standing person keeps her own track."""
import numpy as np

from keypose_flow.persons.tracks import _link


def _box(cu, h=120.0):
    return np.array([cu - 0.25 * h, 100.0, cu + 0.25 * h, 100.0 + h])


def test_walker_crossing_a_standing_person_keeps_her_track():
    frames = np.arange(0, 100, 10)
    walker_u = 40.0 + 20.0 * np.arange(len(frames))      # 20 px per search, 1/6 of her height
    stand_u = 112.0                                        # she passes it between searches 3 and 4
    dets = []
    for k, wu in enumerate(walker_u):
        # the walker scores higher than the standing person; at the crossing she is nearer the standing
        # person's last box than her own last box
        dets.append((np.stack([_box(wu), _box(stand_u)]), np.array([1.0, 0.5])))
    tracks = _link(dets, frames, max_skip=2)
    assert len(tracks) == 2
    for tr in tracks:
        cu = (tr["boxes"][:, 0] + tr["boxes"][:, 2]) / 2
        moving = np.ptp(cu) > 50
        if moving:
            np.testing.assert_allclose(cu, walker_u)
        else:
            np.testing.assert_allclose(cu, stand_u)
        assert len(tr["frames"]) == len(frames)


def test_missed_search_is_bridged_at_constant_velocity():
    frames = np.arange(0, 60, 10)
    u = 50.0 + 30.0 * np.arange(len(frames))
    dets = [(np.stack([_box(x)]), np.array([1.0])) for x in u]
    dets[3] = (np.zeros((0, 4)), np.zeros(0))                 # one search misses her
    tracks = _link(dets, frames, max_skip=2)
    assert len(tracks) == 1 and list(tracks[0]["frames"]) == [0, 10, 20, 40, 50]
