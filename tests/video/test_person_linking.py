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


def _track(frames, boxes):
    frames = np.asarray(frames, int)
    return {"k": list(range(len(frames))), "frames": frames, "boxes": np.asarray(boxes, float),
            "scores": np.ones(len(frames))}


def test_a_track_continuing_the_target_is_joined():
    """Stress w26: her first two sightings form a track of their own and the target's starts 50 frames
    later (searches missed her in between: more than max_skip) at her place; a person standing elsewhere
    before her first sighting, and a track seen at the same time as hers, stay apart."""
    from keypose_flow.person_config import PersonConfig
    from keypose_flow.persons.tracks import _link, join_continuations

    cfg = PersonConfig()
    target = _track([60, 70, 80], [_box(150.0), _box(160.0), _box(170.0)])
    early = _track([0, 10], [_box(140.0, 130.0), _box(146.0, 130.0)])      # her, a pyramid step higher
    standing = _track([0, 10, 20], [_box(40.0)] * 3)                       # someone else, far to the left
    overlap = _track([50, 60, 70], [_box(150.0)] * 3)                      # seen with her: never joined
    # the linking alone keeps her two pieces apart (five searches missed between them)
    dets = [(np.stack([b]), np.ones(1)) for b in early["boxes"]] + [(np.zeros((0, 4)), np.zeros(0))] * 5 \
        + [(np.stack([b]), np.ones(1)) for b in target["boxes"]]
    assert len(_link(dets, np.arange(0, 100, 10)[:len(dets)], max_skip=cfg.max_skip)) == 2
    out, t, n = join_continuations([standing, target, early, overlap], 1, cfg)
    assert n == 1 and len(out) == 3
    assert out[t]["frames"].tolist() == [0, 10, 60, 70, 80]
    assert out[t]["boxes"][0].tolist() == early["boxes"][0].tolist()
    assert any(c is standing for c in out) and any(c is overlap for c in out)
    # switched off: nothing changes
    out0, t0, n0 = join_continuations([standing, target, early], 1, PersonConfig(join_max_offset=0.0))
    assert n0 == 0 and t0 == 1 and len(out0) == 3


def test_a_continuation_of_another_height_is_not_joined():
    """A HOG window 1.6x her height at her place (her legs or upper body at another pyramid level, or
    someone nearer the camera) would set a wrong template scale for the frames it fills: refused."""
    from keypose_flow.person_config import PersonConfig
    from keypose_flow.persons.tracks import join_continuations

    target = _track([60, 70, 80], [_box(150.0)] * 3)
    tall = _track([0, 10], [_box(150.0, 192.0)] * 2)
    out, t, n = join_continuations([target, tall], 0, PersonConfig())
    assert n == 0 and len(out) == 2


def test_a_track_after_the_target_is_joined_and_the_nearest_first():
    from keypose_flow.person_config import PersonConfig
    from keypose_flow.persons.tracks import join_continuations

    target = _track([0, 10, 20], [_box(100.0)] * 3)
    near = _track([40, 50], [_box(110.0)] * 2)
    farther = _track([60, 70], [_box(135.0)] * 2)                          # 0.36 person heights from her last
    out, t, n = join_continuations([target, farther, near], 0, PersonConfig())
    # near joins first (0.10); then farther lies 0.26 person heights from her new last sighting
    assert n == 2 and len(out) == 1 and out[0]["frames"].tolist() == [0, 10, 20, 40, 50, 60, 70]
