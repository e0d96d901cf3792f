"""Foot contact: stance labels, sliding and height metrics, penalty terms."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.feet import (CLEARANCE, FOOT_BONES, Contacts, FootContactTerm, PlantedFeetTerm,
                               mask_runs, detect_contacts, drop_short_runs, foot_contact_penalty,
                               foot_metrics, foot_points, hysteresis, measure_clearance,
                               planted_feet_penalty, swing_stance)
from keypose_flow.mocap import forward_kinematics
from keypose_flow.mocap.dataset import load_split
from keypose_flow.mocap.standard import standard_skeleton

SK = standard_skeleton()


def _feet_motion(T=75, fps=25.0, left_v=(0.0, 0.0), right_v=(0.0, 0.0), noise=0.0, lift=0.0, seed=0):
    """Joints (T, B, 3) whose four foot points sit at their clearance and move at constant velocities
    (m/s); the other joints stay at the origin (the foot functions read only the foot bones)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fps
    J = np.zeros((T, SK.n_bones, 3))
    base = {"ltibia": (0.1, 0.0), "lfoot": (0.11, -0.12), "rtibia": (-0.1, 0.0), "rfoot": (-0.11, -0.12)}
    for f, (pair, v) in enumerate(zip(FOOT_BONES, (left_v, right_v))):
        for p, b in enumerate(pair):
            xy = np.asarray(base[b]) + np.outer(t, v)
            J[:, SK.index(b), :2] = xy
            J[:, SK.index(b), 2] = CLEARANCE[p] + lift
    return J + rng.normal(scale=noise, size=J.shape)


def test_hysteresis_and_short_runs():
    on = np.array([0, 1, 0, 0, 0, 0, 1, 0, 0], bool)
    off = np.array([0, 0, 0, 1, 0, 0, 0, 0, 1], bool)
    np.testing.assert_array_equal(hysteresis(on, off), [0, 1, 1, 0, 0, 0, 1, 1, 0])
    with pytest.raises(ValueError, match="both True"):
        hysteresis(on, on)
    m = np.array([1, 1, 0, 1, 0, 0, 1, 1, 1, 0], bool)[:, None].repeat(2, 1)
    m[:, 1] = ~m[:, 1]
    out = drop_short_runs(m, 2)
    np.testing.assert_array_equal(out[:, 0], [1, 1, 0, 0, 0, 0, 1, 1, 1, 0])
    np.testing.assert_array_equal(out[:, 1], [0, 0, 0, 0, 1, 1, 0, 0, 0, 0])
    edge = drop_short_runs(m, 2, interior_only=True)
    np.testing.assert_array_equal(edge[:, 0], [1, 1, 0, 0, 0, 0, 1, 1, 1, 0])
    np.testing.assert_array_equal(edge[:, 1], [0, 0, 0, 0, 1, 1, 0, 0, 0, 1])


def test_planted_feet_do_not_slide_and_penalty_is_zero():
    J = _feet_motion(noise=1e-5)
    c = detect_contacts(SK, J, 25.0)
    assert c.points.all()
    m = foot_metrics(SK, J, 25.0, c)
    assert np.all(m["sliding_cm_s"] < 0.1) and np.all(m["height_cm"] < 0.01)
    np.testing.assert_array_equal(m["duty_factor"], [1.0, 1.0])
    exact = _feet_motion()
    assert FootContactTerm(SK, c, 25.0)(exact) == pytest.approx(0.0, abs=1e-20)
    assert PlantedFeetTerm(SK, 25.0)(exact) == pytest.approx(0.0, abs=1e-20)


def test_dragged_foot_measures_its_speed():
    J = _feet_motion(T=100, left_v=(0.10, 0.0), right_v=(0.0, 0.0), noise=1e-4, seed=3)
    m = foot_metrics(SK, J, 25.0)
    assert m["sliding_cm_s"][0] == pytest.approx(10.0, abs=0.5)
    assert m["sliding_cm_s"][1] < 0.8
    # a diagonal drag at 10 cm/s on the right foot at 60 frames/s
    J = _feet_motion(T=120, fps=60.0, right_v=(0.0707, -0.0707), noise=2e-5, seed=4)
    assert foot_metrics(SK, J, 60.0)["sliding_cm_s"][1] == pytest.approx(10.0, abs=0.5)


def test_height_error_and_labels_of_a_hovering_foot():
    J = _feet_motion(lift=0.02)
    m = foot_metrics(SK, J, 25.0)
    np.testing.assert_allclose(m["height_cm"], [2.0, 2.0], atol=1e-9)
    # 8 cm up is never a stance, whatever its speed
    assert not detect_contacts(SK, _feet_motion(lift=0.08), 25.0).points.any()


def test_penalty_grows_with_drift_and_height():
    stance = np.ones((75, 2), bool)
    p = [foot_contact_penalty(_feet_motion(left_v=(v, 0.0)), stance, 25.0) for v in (0.0, 0.05, 0.1, 0.2)]
    assert p[0] == 0.0 and p[1] < p[2] < p[3]
    assert p[3] / p[2] == pytest.approx(4.0, rel=1e-9)           # quadratic in the sliding speed
    term = FootContactTerm(SK, stance, 25.0, w_slide=0.0)
    assert term(_feet_motion(lift=0.01)) < term(_feet_motion(lift=0.02))
    # same sliding speed at another frame rate: the same penalty (sums expressed at 25 frames/s)
    J50 = _feet_motion(T=150, fps=50.0, left_v=(0.1, 0.0))
    assert foot_contact_penalty(J50, np.ones((150, 2), bool), 50.0) == pytest.approx(p[2], rel=0.01)
    # swing frames are free
    free = FootContactTerm(SK, np.zeros((75, 2), bool), 25.0)
    assert free(_feet_motion(left_v=(1.0, 0.0), lift=0.3)) == 0.0
    # Gaussian form: 1 sigma of height on every planted (frame, point) at 25 fps costs 1/2 per term
    g = FootContactTerm.from_sigmas(SK, stance, 25.0, sigma_height=0.01, sigma_speed=0.05)
    assert g(_feet_motion(lift=0.01)) == pytest.approx(0.5 * 75 * 4)
    assert g(_feet_motion(left_v=(0.05, 0.0))) == pytest.approx(0.5 * 74 * 2)
    assert PlantedFeetTerm.from_sigmas(SK, 25.0, sigma_height=0.01)(_feet_motion(lift=0.01)) == \
        pytest.approx(0.5 * 75 * 4)
    with pytest.raises(ValueError, match=r"\(T, 2\)"):
        FootContactTerm(SK, np.ones((75, 3), bool), 25.0)


def test_previous_frame_ties_consecutive_windows():
    J = _feet_motion(T=40, left_v=(0.0, 0.0))
    stance = np.ones((40, 2, 2), bool)
    first, second = J[:20], J[20:]
    prev = (first[-1], stance[19])
    tied = FootContactTerm(SK, stance[20:], 25.0, previous=prev)
    assert tied(second) == pytest.approx(0.0, abs=1e-20)
    jumped = second + np.array([0.1, 0.0, 0.0])                    # the second window starts 10 cm away
    assert FootContactTerm(SK, stance[20:], 25.0)(jumped) == pytest.approx(0.0, abs=1e-18)
    assert tied(jumped) == pytest.approx(4 * 0.01)                 # four planted points, (0.1 m)²
    free = FootContactTerm(SK, stance[20:], 25.0, previous=(first[-1], np.zeros((2, 2), bool)))
    assert free(jumped) == pytest.approx(0.0, abs=1e-18)
    with pytest.raises(ValueError, match="previous"):
        FootContactTerm(SK, stance[20:], 25.0, previous=(first[-1][:5], stance[19]))


def test_golf_term_penalises_drift_not_location():
    still = _feet_motion() + np.array([3.0, -2.0, 0.0])            # anywhere on the ground
    assert planted_feet_penalty(still, 25.0) == pytest.approx(0.0, abs=1e-18)
    d = [planted_feet_penalty(_feet_motion(left_v=(v, 0.0)), 25.0) for v in (0.02, 0.04)]
    assert 0 < d[0] < d[1] and d[1] / d[0] == pytest.approx(4.0, rel=1e-9)
    anchored = PlantedFeetTerm(SK, 25.0, anchor=foot_points(SK, still)[0, :, :, :2])
    assert anchored(still) == pytest.approx(0.0, abs=1e-18)
    assert anchored(_feet_motion()) > 1.0                          # 3.6 m away from its anchor


def test_swing_stance_releases_a_rising_or_pivoting_point():
    T = 50
    J = _feet_motion(T=T)
    ra, rb = SK.index("rtibia"), SK.index("rfoot")
    J[30:, ra, 2] += np.linspace(0.0, 0.15, T - 30)                  # trailing heel rises to 15 cm
    J[30:, rb, 0] += np.linspace(0.0, 0.10, T - 30)                  # ... its ball swivels 10 cm
    J[:, SK.index("lfoot"), 2] -= 0.04                               # lead ball rolls down: still planted
    m = swing_stance(SK, J)
    assert m[:, 0].all()                                             # lead foot planted throughout
    heel, ball = m[:, 1, 0], m[:, 1, 1]
    assert heel[:30].all() and not heel[-5:].any()
    assert ball[:30].all() and not ball[-5:].any()
    first_up = 30 + int(np.argmax(np.linspace(0.0, 0.15, T - 30) > 0.03))
    assert heel[first_up - 1] and not heel[first_up]                 # rise limit 3 cm
    with pytest.raises(ValueError, match="positive"):
        swing_stance(SK, J, rise=0.0)


def test_golf_term_with_stance_labels_ignores_the_unplanted_points():
    T = 50
    J = _feet_motion(T=T)
    ra = SK.index("rtibia")
    lifted = J.copy()
    lifted[30:, ra, 2] += 0.15
    lifted[30:, ra, 0] += 0.10
    planted = np.ones((T, 2, 2), bool)
    planted[30:, 1, 0] = False
    term = PlantedFeetTerm(SK, 25.0, planted=planted)
    assert term(J) == pytest.approx(0.0, abs=1e-18)
    assert term(lifted) == pytest.approx(0.0, abs=1e-18)             # the released heel is free
    assert PlantedFeetTerm(SK, 25.0)(lifted) > 0.1                   # all planted: it pays
    slid = lifted.copy()
    slid[:30, ra, 0] += np.linspace(0.0, 0.05, 30)                  # drift while planted
    t = term.terms(slid)
    assert t["drift"] > 0 and t["height"] == pytest.approx(0.0, abs=1e-18)
    # drift is measured from the point's mean planted position: 0.05 m linear ramp over 30 frames
    ramp = np.linspace(0.0, 0.05, 30)
    assert t["drift"] == pytest.approx(((ramp - ramp.mean()) ** 2).sum(), rel=1e-9)
    with pytest.raises(ValueError, match="frames of stance labels"):
        term(J[:40])


def test_golf_model_stance_keeps_the_lead_foot_and_releases_the_trailing_heel():
    from keypose_flow.motion_model import load_shipped
    from keypose_flow.feet import golf_stance
    model = load_shipped("golf")
    phase = np.linspace(0.0, 1.0, 41)
    m = golf_stance(model, np.zeros(model.n_components), phase)
    assert m.shape == (41, 2, 2)
    assert m[0].all()                                                # address: both feet planted
    assert m[:, 0, 1].mean() > 0.8 and m[-1, 0].all()                # lead foot: planted at the finish
    assert not m[-1, 1, 0]                                           # trailing heel up at the finish
    assert 0.5 < m[:, 1, 0].mean() < 0.9


def test_prebuilt_term_equals_the_one_off_penalty():
    """The term built once (what the refiner calls per evaluation; its speed: benchmarks/foot_term.py)
    gives the one-off function's value."""
    rng = np.random.default_rng(0)
    J = rng.normal(size=(120, SK.n_bones, 3))
    stance = rng.random((120, 2, 2)) < 0.6
    term = FootContactTerm(SK, stance, 25.0)
    assert term(J) == pytest.approx(foot_contact_penalty(J, stance, 25.0, SK))
    assert term(J) == term(J.copy())


@pytest.fixture(scope="module")
def walking_trials(cmu_dir):
    out = []
    for tr in load_split(cmu_dir, "walking", "train"):
        J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
        out.append((tr, J))
    return out


def test_cmu_stance_phases_follow_foot_height(walking_trials):
    """Per full gait cycle of a foot (stance start to the next stance start): one stance of each foot
    (two stance phases), duty factor 0.55-0.7; planted points are low, every swing lifts the foot."""
    duty = []
    for tr, J in walking_trials:
        c = detect_contacts(tr.skeleton, J, tr.fps)
        st = c.stance
        P = foot_points(tr.skeleton, J)
        z = P[..., 2] - CLEARANCE
        assert np.percentile(z[c.points], 95) < 0.04 and np.median(np.abs(z[c.points])) < 0.02, tr.name
        for f in range(2):
            k, s, e = mask_runs(st[:, f:f + 1])
            other = mask_runs(st[:, 1 - f:2 - f])[1]
            assert len(s) >= 2, tr.name
            for i in range(len(s) - 1):
                assert e[i] < s[i + 1]
                assert np.max(z[e[i]:s[i + 1], f, 0]) > 0.10, (tr.name, f, i)   # the swing lifts the ankle
                if s[i] > 0:                                                   # full cycles only
                    assert np.sum((other > s[i]) & (other < s[i + 1])) == 1, (tr.name, f, i)
                    duty.append((e[i] - s[i]) / (s[i + 1] - s[i]))
    duty = np.array(duty)
    assert len(duty) >= 16
    assert 0.55 <= duty.mean() <= 0.7 and np.all((duty > 0.45) & (duty < 0.75)), duty.round(2)


def test_clearance_table_matches_the_data(cmu_dir):
    np.testing.assert_allclose(measure_clearance(cmu_dir), CLEARANCE, atol=0.0015)


def test_contacts_window_and_artefact():
    c = detect_contacts(SK, _feet_motion(T=30), 25.0)
    w = c.window(5, 15)
    assert isinstance(w, Contacts) and w.points.shape == (10, 2, 2)
    a = c.to_artefact()
    assert a["stance"].shape == (30, 2) and list(a["point_names"]) == ["ankle", "ball"]


def test_minimising_the_term_recovers_the_stride_of_the_model():
    """A walk whose root advances 30 % too fast slides; minimising the foot term over the stride factor
    (labels of the sliding motion) brings it back near the model's own stride and cuts the sliding."""
    from scipy.optimize import minimize_scalar

    from keypose_flow.motion_model import load_shipped
    m = load_shipped("walking")
    a = m.train_coeffs[2]
    L, D, fps = m.stride_length(a)[0], m.cycle_duration(a)[0], 25.0
    t = np.arange(int(2 * D * fps)) / fps

    def joints(k):
        return m.joints((t / D) % 1.0, a, np.stack([k * L * t / D, np.zeros_like(t)], 1), np.zeros_like(t))

    c = detect_contacts(m.skeleton, joints(1.3), fps)
    term = FootContactTerm(m.skeleton, c, fps, w_height=0.0)
    best = minimize_scalar(lambda k: term(joints(k)), bounds=(0.5, 1.5), method="bounded").x
    assert 0.9 < best < 1.05
    before = foot_metrics(m.skeleton, joints(1.3), fps, c)["sliding_cm_s_mean"]
    after = foot_metrics(m.skeleton, joints(best), fps, c)["sliding_cm_s_mean"]
    assert before > 25 and after < 0.4 * before


def test_evaluate_feet_uses_ground_truth_labels():
    from keypose_flow.feet import evaluate_feet
    gt = _feet_motion(T=50)
    slid = _feet_motion(T=50, left_v=(0.2, 0.0))
    valid = np.ones(50, bool)
    valid[:5] = False
    scene = {"fps": 25.0, "groundtruth": {"joints": gt}}
    e = evaluate_feet({"joints": slid, "valid": valid}, scene, SK)
    assert e["foot_labels"] == "groundtruth" and e["foot_duty"] == 1.0
    assert e["foot_sliding_cm_s"] == pytest.approx(10.0)                 # left 20 cm/s, right 0
    assert e["gt_foot_sliding_cm_s"] == pytest.approx(0.0, abs=1e-9)
    assert e["foot_drift_cm"] > e["gt_foot_drift_cm"] == pytest.approx(0.0, abs=1e-9)
    own = evaluate_feet({"joints": slid}, {"fps": 25.0}, SK)
    assert own["foot_labels"] == "self" and "gt_foot_sliding_cm_s" not in own
    with pytest.raises(ValueError, match="no groundtruth"):
        evaluate_feet({"joints": slid}, {"fps": 25.0}, SK, labels="groundtruth")
