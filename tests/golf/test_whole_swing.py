"""The whole golf clip: the model's stand and follow-through, the initializer's provenance, the windows."""
import numpy as np
import pytest

from keypose_flow.mocap.cycles import golf_bounds, warp_times
from keypose_flow.motion_model import golf_key_phases, load_shipped, train_motion_model
from keypose_flow.refine.initialize import (EXTRAPOLATED, HELD, INTERPOLATED, REFINED, InitSettings, frame_kinds,
                                            interpolate_track, whole_clip_windows)


def test_golf_bounds_extend_at_the_swing_rate():
    kp = golf_key_phases(0.45, lead=0.3, follow=0.6)
    np.testing.assert_allclose(kp, np.array([0.3, 0.75, 1.3]) / 1.9)
    kf, ph = golf_bounds(np.array([100, 145, 200]), kp)
    np.testing.assert_allclose(ph, np.r_[0.0, kp, 1.0])
    np.testing.assert_allclose(kf, [70, 100, 145, 200, 260])           # 0.3 and 0.6 of the 100-frame swing
    # a model without stand and follow-through is the old address -> finish one
    kf0, ph0 = golf_bounds(np.array([100, 145, 200]), np.array([0.0, 0.45, 1.0]))
    np.testing.assert_allclose(kf0, [100, 145, 200])
    with pytest.raises(ValueError, match="increase"):
        golf_bounds(np.array([1, 2, 3]), np.array([0.5, 0.2, 0.9]))
    t = warp_times(kf, ph, np.linspace(0, 1, 5))
    assert t[0] == pytest.approx(70) and t[-1] == pytest.approx(260)


def test_shipped_golf_model_spans_the_stand_and_the_arms_coming_down():
    m = load_shipped("golf")
    a, top, f = m.key_phases
    assert 0 < a < top < f < 1
    assert (a / (f - a)) == pytest.approx(0.3) and ((1 - f) / (f - a)) == pytest.approx(0.6)
    sk = m.skeleton
    hands = lambda J: 0.5 * (J[:, sk.index("lhand"), 2] + J[:, sk.index("rhand"), 2])   # noqa: E731
    mu = np.array([0.0, a, f, 1.0])
    z = np.array([hands(m.joints(mu, np.repeat(c[None], 4, 0), np.zeros((4, 2)), np.zeros(4)))
                  for c in m.train_coeffs])
    assert np.all(np.abs(z[:, 0] - z[:, 1]) < 0.05)          # the stand is the address, still
    # after the finish some swings lower the arms (64_06 by 70 cm), none raises them by much
    assert (z[:, 2] - z[:, 3]).max() > 0.5 and (z[:, 3] - z[:, 2]).max() < 0.2


def test_training_with_and_without_the_extra_phases(cmu_dir):
    m0 = train_motion_model(cmu_dir, "golf", lead=0.0, follow=0.0)
    assert m0.key_phases[0] == 0 and m0.key_phases[-1] == 1
    m1 = train_motion_model(cmu_dir, "golf")
    # the swing itself is the same motion: at the key phases the mean poses agree within a few cm
    J0 = m0.joints(m0.key_phases, np.zeros((3, m0.n_components)), np.zeros((3, 2)), np.zeros(3))
    J1 = m1.joints(m1.key_phases, np.zeros((3, m1.n_components)), np.zeros((3, 2)), np.zeros(3))
    assert np.abs(J0 - J1).max() < 0.08
    # seconds per unit of phase: the swing's seconds / its phase span
    np.testing.assert_allclose(m1.train_durations * (m1.key_phases[-1] - m1.key_phases[0]), m0.train_durations)


def _track(frames, key_phases):
    K = len(frames)
    return dict(frames=np.asarray(frames), ground_xy=np.zeros((K, 2)), heading=np.zeros(K),
                alpha=np.zeros((K, 2)), key=np.arange(K), key_phases=np.asarray(key_phases), n_frames=200)


def test_initializer_extrapolates_then_holds_and_marks_it():
    kp = golf_key_phases(0.45, 0.3, 0.6)
    tr = _track([50, 95, 150], kp)
    init = interpolate_track(tr["frames"], tr["ground_xy"], tr["heading"], tr["alpha"], tr["key"], kp, 240,
                             periodic=False)
    F = 100 / (kp[2] - kp[0])                                   # frames per unit of phase
    assert init.valid.all()
    t = np.arange(240)
    np.testing.assert_allclose(init.phase[20:50], np.clip(kp[0] - (50 - t[20:50]) / F, 0, 1))
    assert init.phase[0] == 0.0 and init.phase[239] == 1.0
    np.testing.assert_allclose(init.phase[151:200], kp[2] + (t[151:200] - 150) / F)
    assert np.all(init.kind[50:151] == INTERPOLATED)
    assert np.all(init.kind[21:50] == EXTRAPOLATED) and np.all(init.kind[:20] == HELD)
    assert np.all(init.kind[151:210] == EXTRAPOLATED) and np.all(init.kind[211:] == HELD)
    off = interpolate_track(tr["frames"], tr["ground_xy"], tr["heading"], tr["alpha"], tr["key"], kp, 200,
                            periodic=False, settings=InitSettings(golf_whole_clip=False))
    assert off.valid.sum() == 101 and np.all(off.phase[:50] == kp[0]) and np.all(off.kind[:50] == HELD)


def test_frame_kinds_and_whole_clip_windows():
    kind = np.array([HELD, EXTRAPOLATED, INTERPOLATED, INTERPOLATED, EXTRAPOLATED, HELD], np.int8)
    np.testing.assert_array_equal(frame_kinds(6, kind, [(0, 5)]), [HELD, EXTRAPOLATED, REFINED, REFINED,
                                                                   EXTRAPOLATED, HELD])
    np.testing.assert_array_equal(frame_kinds(3, None), [INTERPOLATED] * 3)
    with pytest.raises(ValueError):
        frame_kinds(4, kind)
    valid = np.ones(100, bool)
    assert whole_clip_windows([(20, 40)], valid) == [(0, 99)]
    assert whole_clip_windows([(10, 30), (60, 80)], valid) == [(0, 45), (46, 99)]
    valid[:5] = False
    assert whole_clip_windows([(20, 40)], valid) == [(5, 99)]
    assert whole_clip_windows([], valid) == []


def test_the_phase_passes_through_the_impact_anchor():
    kp = golf_key_phases(0.45, 0.3, 0.6)
    mu_i = kp[1] + 0.44 * (kp[2] - kp[1])
    args = (np.array([50, 95, 150]), np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2)), np.arange(3), kp, 240)
    plain = interpolate_track(*args, periodic=False)
    bent = interpolate_track(*args, periodic=False, anchors=[(105, mu_i)])
    assert bent.phase[105] == pytest.approx(mu_i) and plain.phase[105] < mu_i
    np.testing.assert_allclose(bent.phase[95], kp[1]) and np.testing.assert_allclose(bent.phase[150], kp[2])
    assert np.all(np.diff(bent.phase[95:151]) > 0)
    # an anchor outside (top, finish) or out of order is ignored
    for bad in ([(160, mu_i)], [(105, kp[2] + 0.01)]):
        np.testing.assert_allclose(interpolate_track(*args, periodic=False, anchors=bad).phase, plain.phase)


def test_model_impact_phase_is_between_top_and_finish():
    from keypose_flow.motion_model import golf_impact_phase
    m = load_shipped("golf")
    mu = golf_impact_phase(m)
    frac = (mu - m.key_phases[1]) / (m.key_phases[2] - m.key_phases[1])
    assert 0.40 < frac < 0.50                       # the training swings: 0.42-0.50 of top -> finish
    with pytest.raises(ValueError):
        golf_impact_phase(load_shipped("walking"))
