"""keypose_flow.detect.shaft: the club shaft from line segments, the top from the shaft and the hands."""
import cv2
import numpy as np

from keypose_flow.detect.shaft import image_top, is_thin_bar, top_from_motion, top_from_shaft, track_shaft


def _swing_frames(T=40, top=22, seed=0):
    """A grey textured scene with a static step edge (a 'fairway stripe') crossing the golfer's box and a
    dark shaft pivoting about the 'hands' (160, 120): 40° -> 150° at the top (frame ``top``), then back."""
    rng = np.random.default_rng(seed)
    base = np.full((240, 320), 120, np.uint8)
    base[150:, :] = 90                                         # a long horizontal step edge at v = 150
    base = cv2.add(base, rng.integers(0, 12, base.shape, dtype=np.uint8))
    ang = np.where(np.arange(T) <= top, 40 + 110 * np.arange(T) / top,
                   150 - 160 * (np.arange(T) - top) / max(T - top - 1, 1))
    frames = []
    for t in range(T):
        f = base.copy()
        a = np.radians(ang[t])
        p0 = np.array([160.0, 120.0])
        p1 = p0 + 70 * np.array([np.cos(a), np.sin(a)])
        cv2.line(f, tuple(int(x) for x in p0), tuple(int(x) for x in p1), 20, 3, cv2.LINE_AA)
        frames.append(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    return np.stack(frames), np.mod(np.radians(ang), np.pi)


def test_the_shaft_is_found_and_the_static_edge_is_not():
    frames, truth = _swing_frames()
    tr = track_shaft(frames, np.array([130.0, 60.0, 190.0, 200.0]))
    assert tr.found.mean() > 0.8
    err = np.degrees(np.abs(np.angle(np.exp(2j * (tr.angle - truth))) / 2))
    assert np.nanmedian(err) < 3.0 and np.nanmax(err) < 8.0
    # the step edge at v = 150 is horizontal and always there: never taken for the shaft
    v_mid = 0.5 * (tr.segment[:, 1] + tr.segment[:, 3])
    flat = np.degrees(np.minimum(tr.angle, np.pi - tr.angle)) < 5
    assert not np.any(flat & (np.abs(v_mid - 150) < 3))


def test_thin_bar_and_step_edge():
    img = np.full((100, 100), 150, np.float32)
    img[:, 50:] = 60                                           # a step at u = 50
    cv2.line(img, (20, 10), (20, 90), 30, 3)                   # a dark bar at u = 20
    assert is_thin_bar(img, np.array([21.5, 10, 21.5, 90]))
    assert not is_thin_bar(img, np.array([49.5, 10, 49.5, 90]))


def test_top_from_shaft_is_where_the_turn_stops():
    frames, _ = _swing_frames(top=22)
    tr = track_shaft(frames, np.array([130.0, 60.0, 190.0, 200.0]))
    top = top_from_shaft(tr.angle, 0, 39)
    assert top is not None and abs(top - 22) <= 2
    # no turn, no top
    still = np.full(40, 0.7)
    assert top_from_shaft(still, 0, 39) is None


def test_top_from_motion_is_the_valley_between_backswing_and_downswing():
    t = np.arange(100)
    m = np.zeros(100)
    m[20:45] = np.sin(np.pi * (t[20:45] - 20) / 25) * 0.3          # backswing, stops at 45
    m[47:60] = np.linspace(0.05, 0.8, 13)                           # downswing up to the impact at 59
    m[60:70] = 0.5
    top, impact = top_from_motion(m, 10, 90)
    assert abs(impact - 59) <= 1 and 44 <= top <= 47
    # the still address before the take-away is no valley
    assert top_from_motion(np.r_[np.zeros(30), np.linspace(0, 1, 20), np.zeros(10)], 0, 59)[0] is None


def test_image_top_prefers_agreement_then_the_hands():
    m = np.r_[np.zeros(10), np.linspace(0.2, 0.5, 10), np.linspace(0.5, 0.02, 10), np.linspace(0.02, 1, 10),
              np.zeros(10)]
    frames, _ = _swing_frames(T=50, top=29)
    tr = track_shaft(frames, np.array([130.0, 60.0, 190.0, 200.0]))
    t, src = image_top(m, tr.angle, 5, 45)
    assert src == "hands+shaft" and abs(t - 29) <= 2
    t2, src2 = image_top(m, None, 5, 45)
    assert src2 == "hands" and abs(t2 - 29) <= 2
    assert image_top(None, None, 5, 45) == (None, "none")
