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


def _hist(colour):
    """A one-colour hue-saturation histogram (12 x 6 bins) of a uniform patch."""
    import cv2

    from keypose_flow.persons.tracks import person_histogram

    frame = np.zeros((240, 320, 3), np.uint8)
    frame[:] = colour
    return person_histogram(frame, np.array([100.0, 40.0, 164.0, 168.0]),
                            __import__("keypose_flow.person_config", fromlist=["PersonConfig"]).PersonConfig())


def test_clothing_keeps_two_crossing_walkers_apart():
    """A passer-by walks fast towards a slow walker; one search misses both where they cross, and after it
    the passer-by's constant-velocity prediction lands on the walker (stress w43 under a pan). By position
    alone the tracks swap people; with the colour term each keeps her own."""
    frames = np.arange(0, 70, 10)
    a_u = np.array([150.0, 150.0, 150.0, 140.0, np.nan, 150.0, 150.0])     # the walker, slow
    b_u = np.array([np.nan, 30.0, 66.0, 96.0, np.nan, 186.0, 230.0])       # the passer-by, 3-4 px a frame
    purple, green = _hist((160, 40, 160)), _hist((40, 160, 40))
    dets, hists = [], []
    for k, f in enumerate(frames):
        if f == 40:
            dets.append((np.zeros((0, 4)), np.zeros(0)))
            hists.append([])
            continue
        if np.isnan(b_u[k]):
            dets.append((np.stack([_box(a_u[k])]), np.array([1.0])))
            hists.append([purple])
            continue
        dets.append((np.stack([_box(a_u[k]), _box(b_u[k], 115.0)]), np.array([1.0, 0.8])))
        hists.append([purple, green])
    by_position = _link(dets, frames, max_skip=2)
    by_both = _link(dets, frames, max_skip=2, hists=hists, appearance_weight=2.0)
    height = lambda tr: set(np.round(tr["boxes"][:, 3] - tr["boxes"][:, 1]))  # noqa: E731  (120 / 115 px)
    assert any(len(height(tr)) > 1 for tr in by_position)                  # swapped by position alone
    long = [tr for tr in by_both if len(tr["frames"]) >= 5]
    assert len(long) == 2 and all(len(height(tr)) == 1 for tr in long)


def test_same_clothes_leave_the_position_linking_as_it_was():
    frames = np.arange(0, 60, 10)
    u = 50.0 + 30.0 * np.arange(len(frames))
    dets = [(np.stack([_box(x)]), np.array([1.0])) for x in u]
    h = _hist((90, 90, 200))
    a = _link(dets, frames, max_skip=2)
    b = _link(dets, frames, max_skip=2, hists=[[h] for _ in frames], appearance_weight=2.0)
    assert [list(t["frames"]) for t in a] == [list(t["frames"]) for t in b]


def test_person_histogram_sums_to_one_and_tells_colours_apart():
    from keypose_flow.persons.tracks import _bhattacharyya

    p, g = _hist((160, 40, 160)), _hist((40, 160, 40))
    assert p.shape == (12, 6) and abs(float(p.sum()) - 1.0) < 1e-5
    assert _bhattacharyya(p, p) < 1e-3 and _bhattacharyya(p, g) > 0.9


def test_weight_zero_is_the_position_linking():
    frames = np.arange(0, 60, 10)
    u = 50.0 + 30.0 * np.arange(len(frames))
    dets = [(np.stack([_box(x), _box(x + 80.0)]), np.array([1.0, 0.5])) for x in u]
    hists = [[_hist((160, 40, 160)), _hist((40, 160, 40))] for _ in frames]
    a = _link(dets, frames, max_skip=2)
    b = _link(dets, frames, max_skip=2, hists=hists, appearance_weight=0.0)
    assert [(list(t["frames"]), t["boxes"].tolist()) for t in a] == [(list(t["frames"]), t["boxes"].tolist()) for t in b]
