"""Joining the target's broken track (`persons.tracks.join_continuations`, #15 / #16 "never on a passer-by").

The whole-frame HOG searches miss a rendered walker for a second or two and her sightings form two tracks;
a track wholly before her first (after her last) sighting is joined to her only when it is where she would
be then (her velocity carried across the gap, in the background's frame), within a bounded gap, of her
height, articulating like a walker and dressed like her. Last session's rule compared raw image positions
with no bound on the gap and no image check: a person standing where she passed, seen later, became "the"
person (the reviewer's repro, `test_a_person_standing_where_she_passed_is_not_joined`).
"""
import cv2
import numpy as np
import pytest

from keypose_flow.person_config import PersonConfig
from keypose_flow.persons import tracks as tracks_mod
from keypose_flow.persons.tracks import JOIN_MAX_GAP_S, _link, join_continuations, track_person

H, W = 240, 320
#: geometry-only settings: the image checks that need a rendered walker are off (articulation), the frames
#: are one colour (clothing agrees)
GEO = PersonConfig(prefer_articulating=False)


def _box(cu, h=120.0, top=60.0):
    """A HOG window (person box 0.8 of its height, 0.5 of its width) centred at ``cu``."""
    return np.array([cu - 0.25 * h, top, cu + 0.25 * h, top + h])


def _track(frames, boxes):
    frames = np.asarray(frames, int)
    return {"k": list(range(len(frames))), "frames": frames, "boxes": np.asarray(boxes, float),
            "scores": np.ones(len(frames))}


def _plain(T, colour=(90, 120, 60)):
    """T frames of one colour (read-only view: no memory)."""
    return np.broadcast_to(np.array(colour, np.uint8), (T, H, W, 3))


def _walker_track(frames, u0=60.0, v=2.0):
    """A walker at 2 px a frame to the right (0.05 of her window height a frame)."""
    f = np.asarray(frames, float)
    return _track(frames, [_box(u0 + v * t) for t in f])


def test_a_continuation_where_she_would_be_is_joined():
    """Stress w26: her first two sightings a track of their own, the target's 50 frames later; the early
    track lies where her velocity puts her then (not where she was last seen), so it is joined, and a
    track seen at the same time as hers is not."""
    target = _walker_track([60, 70, 80])
    early = _walker_track([0, 10])                           # the same walk, 2 s before
    overlap = _track([50, 60, 70], [_box(150.0)] * 3)         # seen with her: never joined
    # the linking alone keeps her two pieces apart (five searches missed between them)
    dets = [(np.stack([b]), np.ones(1)) for b in early["boxes"]] + [(np.zeros((0, 4)), np.zeros(0))] * 4 \
        + [(np.stack([b]), np.ones(1)) for b in target["boxes"]]
    assert len(_link(dets, np.arange(0, 90, 10), max_skip=GEO.max_skip)) == 2
    out, t, n = join_continuations([overlap, target, early], 1, GEO, _plain(100))
    assert n == 1 and len(out) == 2 and any(c is overlap for c in out)
    assert out[t]["frames"].tolist() == [0, 10, 60, 70, 80]
    # switched off: nothing changes
    out0, t0, n0 = join_continuations([overlap, target, early], 1, PersonConfig(join_max_offset=0.0), _plain(100))
    assert n0 == 0 and t0 == 1 and len(out0) == 3


def test_a_track_at_her_last_image_place_is_not_her_when_she_walks_on():
    """A static camera: a track starting 40 frames after her last sighting exactly where she was last seen
    (the old rule's distance 0) is 80 px = 0.83 of her box height from where her walk puts her: refused.
    Standing still herself, she would be there: joined."""
    target = _walker_track([0, 10, 20, 30])
    there = _track([70, 80], [target["boxes"][-1]] * 2)
    out, t, n = join_continuations([target, there], 0, GEO, _plain(100))
    assert n == 0 and len(out) == 2
    still = _track([0, 10, 20, 30], [target["boxes"][-1]] * 4)
    out, t, n = join_continuations([still, there], 0, GEO, _plain(100))
    assert n == 1


def test_positions_are_compared_in_the_background_frame():
    """A camera pans with her for frames 0-30 (the background slides left 3 px a frame; in the image she
    stays at u = 150) and then stops; she walks on out of the view. From frame 70 a person stands at
    u = 150 in the image, where the image last had her (raw distance 0: the old rule joined). In the
    background's frame she walked 3 px a frame and would be 120 px = 1.25 box heights further: refused.
    Had the camera kept panning, the same image track is where her walk puts her: joined; and with no
    camera motion given (a static camera: she stood still) it is joined too."""
    T = 100
    t = np.arange(T)
    pan_then_stop = np.c_[-3.0 * np.minimum(t, 30), np.zeros(T)]
    pan_on = np.c_[-3.0 * t, np.zeros(T)]
    target = _track([0, 10, 20, 30], [_box(150.0)] * 4)
    there = _track([70, 80], [_box(150.0)] * 2)
    assert join_continuations([target, there], 0, GEO, _plain(T), bg=pan_then_stop)[2] == 0
    assert join_continuations([target, there], 0, GEO, _plain(T), bg=pan_on)[2] == 1
    assert join_continuations([target, there], 0, GEO, _plain(T), bg=None)[2] == 1
    with pytest.raises(ValueError, match="bg must be"):
        join_continuations([target, there], 0, GEO, _plain(T), bg=pan_on[:10])


def test_the_gap_is_bounded_in_seconds():
    """Where her walk would put her, but 4 s after her last sighting at 25 fps: refused (a person who
    arrives there much later is not evidence of her); the same 100 frames at 50 fps are 2 s: joined."""
    T = 140
    target = _walker_track([0, 10, 20])
    late = _walker_track([120, 130])
    assert 100 / 25.0 > JOIN_MAX_GAP_S > 100 / 50.0
    assert join_continuations([target, late], 0, GEO, _plain(T), fps=25.0)[2] == 0
    assert join_continuations([target, late], 0, GEO, _plain(T), fps=50.0)[2] == 1
    with pytest.raises(ValueError, match="fps must be"):
        join_continuations([target, late], 0, GEO, _plain(T), fps=0.0)


def test_gap_bound_follows_fps_through_track_person(monkeypatch):
    """`track_person(fps=...)` carries the frame rate to the join (the HOG searches faked)."""
    T = 140
    frames = np.ascontiguousarray(_plain(T))
    seen = {0: 0, 10: 0, 20: 0, 120: 1, 130: 1}

    def fake(img, s, cfg, min_h=0.0, max_h=np.inf):
        t = fake.calls.pop(0) if fake.calls else None
        if t in seen:
            return _box(60.0 + 2.0 * t)[None], np.ones(1)
        return np.zeros((0, 4)), np.zeros(0)

    monkeypatch.setattr(tracks_mod, "_detect_scaled", fake)
    full = list(np.unique(np.r_[np.arange(0, T, 10), T - 1]))
    out = {}
    for fps in (25.0, 50.0):
        fake.calls = list(full)
        tr = track_person(frames, PersonConfig(prefer_articulating=False, follow_misses=0, foreground=False,
                                               static="yes"), fps=fps)
        out[fps] = "joined" in tr.message
    assert out == {25.0: False, 50.0: True}
    with pytest.raises(ValueError, match="fps must be"):
        track_person(frames, PersonConfig(), fps=-1.0)


def test_the_place_tolerance_grows_with_the_gap():
    """Her velocity is fitted to a few jittering boxes, so the prediction's error grows with the gap: a
    track 0.4 box heights (38 px) off her walk is refused 10 frames (0.4 s) after her, joined 50 frames
    (2 s) after (tolerance 0.3 + 0.1 per second: 0.34 and 0.5)."""
    from keypose_flow.persons.tracks import JOIN_SLACK_PER_S

    assert JOIN_SLACK_PER_S == pytest.approx(0.1)
    target = _walker_track([0, 10, 20])
    soon = _walker_track([30, 40], u0=60.0 + 38.4)
    late = _walker_track([70, 80], u0=60.0 + 38.4)
    assert join_continuations([target, soon], 0, GEO, _plain(100))[2] == 0
    assert join_continuations([target, late], 0, GEO, _plain(100))[2] == 1


def test_a_continuation_of_another_height_is_not_joined():
    """A HOG window 1.6x her height at her place (her legs or upper body at another pyramid level, or
    someone nearer the camera) would set a wrong template scale for the frames it fills: refused."""
    target = _track([60, 70, 80], [_box(150.0)] * 3)
    tall = _track([0, 10], [_box(150.0, 192.0, top=-12.0)] * 2)
    assert join_continuations([target, tall], 0, GEO, _plain(100))[2] == 0


def test_the_nearest_is_joined_first_and_repeatedly():
    target = _walker_track([0, 10, 20], u0=60.0)
    near = _walker_track([40, 50], u0=64.0)                  # 4 px off her walk
    farther = _walker_track([70, 80], u0=80.0)               # 20 px off: within 0.3 of 96 px
    out, t, n = join_continuations([target, farther, near], 0, GEO, _plain(100))
    assert n == 2 and len(out) == 1 and out[0]["frames"].tolist() == [0, 10, 20, 40, 50, 70, 80]


def _coloured_frames(T, boxes_colours):
    """Frames of a grey background with boxes (frame -> list of (HOG window, BGR colour)) painted."""
    fr = np.full((T, H, W, 3), 128, np.uint8)
    for t, items in boxes_colours.items():
        for b, col in items:
            p = tracks_mod._shrink(np.asarray(b, float), 0.8, 0.5, 0.02)
            fr[t, max(int(p[1]), 0):int(p[3]), max(int(p[0]), 0):int(p[2])] = col
    return fr


def test_someone_dressed_otherwise_is_not_joined():
    target = _walker_track([0, 10, 20])
    after = _walker_track([40, 50])
    purple, green = (160, 40, 160), (40, 160, 40)
    paint = {int(t): [(b, purple)] for t, b in zip(target["frames"], target["boxes"])}
    same = _coloured_frames(60, {**paint, **{int(t): [(b, purple)] for t, b in zip(after["frames"], after["boxes"])}})
    other = _coloured_frames(60, {**paint, **{int(t): [(b, green)] for t, b in zip(after["frames"], after["boxes"])}})
    assert join_continuations([target, after], 0, GEO, same)[2] == 1
    assert join_continuations([target, after], 0, GEO, other)[2] == 0


# -- articulation and the reviewer's repro: rendered frames ------------------------------------------------


def _scene(T: int, walker_until: int, stander_from: int, seed: int = 0):
    """Static camera, textured background. A walker (legs swinging, period 28 frames) walks right at
    2 px a frame from u = 60 and leaves the view at ``walker_until``; from ``stander_from`` a rigid person
    of her size and colours stands where she passed at frame 40. Returns frames, her HOG windows (NaN
    rows once gone) and the stander's (NaN before)."""
    rng = np.random.default_rng(seed)
    bg = cv2.GaussianBlur(rng.integers(0, 255, (H, W, 3), dtype=np.uint8), (5, 5), 0)
    frames, walker, stander = [], np.full((T, 4), np.nan), np.full((T, 4), np.nan)

    def person(f, cu, a):
        top = 70.0
        hip = (int(cu), int(top + 55))
        cv2.rectangle(f, (int(cu) - 12, int(top)), (int(cu) + 12, int(top) + 55), (30, 30, 200), -1)
        for ang in (a, -0.3 * a):
            foot = (int(hip[0] + 45 * np.sin(ang)), int(hip[1] + 45 * np.cos(ang)))
            cv2.line(f, hip, foot, (200, 40, 40), 9)
        # the HOG window whose person box (0.8 x 0.5 of it) is (cu -+ 22, top .. top + 100)
        return np.array([cu - 55.0, top - 12.5, cu + 55.0, top + 112.5])

    for t in range(T):
        f = bg.copy()
        if t >= stander_from:
            stander[t] = person(f, 60 + 2.0 * 40, 0.35)                     # legs apart, never moving
        if t < walker_until:
            walker[t] = person(f, 60 + 2.0 * t, 0.7 * np.sin(2 * np.pi * t / 28.0))
        frames.append(f)
    return np.stack(frames), walker, stander


def test_a_continuation_must_articulate():
    """Where her walk puts her, her size and colours, but rigid (a standing person, a sign, a golfer
    waiting): refused; her own later sightings, legs swinging, are joined."""
    frames, walker, stander = _scene(70, walker_until=70, stander_from=70)
    target = _track([0, 10, 20], walker[[0, 10, 20]])
    hers = _track([40, 50], walker[[40, 50]])
    assert join_continuations([target, hers], 0, PersonConfig(), frames)[2] == 1
    # the same place and frames, but the sightings painted rigid: her shape at frame 40, every frame
    rigid = frames.copy()
    for t in range(30, 70):
        rigid[t] = frames[40]
    assert join_continuations([target, hers], 0, PersonConfig(), rigid)[2] == 0
    # ... which the geometry alone would have joined
    assert join_continuations([target, hers], 0, GEO, rigid)[2] == 1


def test_a_person_standing_where_she_passed_is_not_joined(monkeypatch):
    """The reviewer's repro end to end (HOG faked on rendered frames): she walks through, is last seen at
    frame 40 and leaves; from frame 80 (three whole-frame searches later: the linking's max_skip does not
    bridge it) a person of her size and colours stands where she passed. Last session's rule joined the
    stander (raw image distance 0, no gap bound, no articulation check) and the clip's "person" after
    frame 40 was the stander."""
    T = 100
    frames, walker, stander = _scene(T, walker_until=45, stander_from=80)
    key = {frames[t].tobytes(): t for t in range(T)}

    def fake(img, s, cfg, min_h=0.0, max_h=np.inf):
        t = key.get(np.ascontiguousarray(img).tobytes())
        if t is None:                                    # searches around the target: nobody
            return np.zeros((0, 4)), np.zeros(0)
        b = [x for x in (walker[t], stander[t]) if np.isfinite(x).all()]
        return np.asarray(b).reshape(-1, 4), np.ones(len(b))

    monkeypatch.setattr(tracks_mod, "_detect_scaled", fake)
    tr = track_person(frames, PersonConfig(foreground=False, follow_misses=0))
    assert tr.success and len(tr.tracks) == 2 and "joined" not in tr.message, tr.message
    c = (tr.boxes[:, 0] + tr.boxes[:, 2]) / 2
    # her frames have her box; after she left, no box (hidden), never the stander's
    assert np.nanmedian(np.abs(c[:41] - (walker[:41, 0] + walker[:41, 2]) / 2)) < 2
    assert not np.isfinite(tr.boxes[55:]).any()


def test_a_golfer_held_in_place_is_not_joined(monkeypatch):
    """With ``hold`` (golf) the box is the median of her detections over the clip: nothing to continue, and
    joining her later sightings only moved the median (stress g17's resize, 98.9 -> 410.5 mm)."""
    frames = np.array(_plain(60))
    frames[:, 0, 0, 0] = np.arange(60)                   # every frame its own bytes
    key = {frames[t].tobytes(): t for t in range(60)}
    seen = {0, 10, 50, 59}                               # two tracks: 0-10 and 50-59, 40 frames apart

    def fake(img, s, cfg, min_h=0.0, max_h=np.inf):
        t = key.get(np.ascontiguousarray(img).tobytes())
        if t in seen:
            return _box(150.0)[None], np.ones(1)
        return np.zeros((0, 4)), np.zeros(0)

    monkeypatch.setattr(tracks_mod, "_detect_scaled", fake)
    cfg = PersonConfig(hold=True, prefer_moving=False, foreground=False, static="yes", max_skip=1)
    tr = track_person(frames, cfg)
    assert tr.success and len(tr.tracks) == 2 and "joined" not in tr.message, tr.message

