"""Placement from the ground contact: a person larger than the standard body, placed too far by the
detections, is recovered at its size and depth from the silhouette alone."""
import numpy as np
import pytest

from keypose_flow.body import BodyModel, standard_body
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.feet import DepthAnchorTerm, SumTerm
from keypose_flow.mocap.skeleton import CMU_BONES
from keypose_flow.motion_model import load_shipped
from keypose_flow.placement import PlacementSettings, foreground_mask, frame_extremes, lowest_point, place_poses
from keypose_flow.refine.poses import scale_about_ground
from keypose_flow.render.parts import render_silhouette


def crown_body(scale: float) -> BodyModel:
    """A body whose head ends at the crown (the CMU head bone's end), like the synthetic people's,
    unlike the standard body's round cap."""
    b = standard_body(scale)
    W = b.weights.copy()
    i = b.part_names.index("head")
    W[i, 1] = 0.0
    W[i, 1, CMU_BONES.index("head")] = 0.15
    W[i, 1, CMU_BONES.index("upperneck")] = 0.85
    return BodyModel(b.part_names, b.radii, W, b.bone_names)


def scene(s_true=1.1, n=16, w=320, h=240, seed=0):
    rng = np.random.default_rng(seed)
    model = load_shipped("walking")
    t = np.arange(n)
    phase = np.mod(0.05 + t / 27.0, 1.0)
    alpha = np.tile(model.train_coeffs[1], (n, 1))
    heading = np.full(n, 0.0)
    xy = np.stack([-0.6 + 1.3 / 25 * t, np.full(n, 6.0)], -1)       # walking across the view, 6 m away
    K = intrinsics(420.0, w, h)
    R, tt = look_at(np.array([0.0, 0.0, 1.6]), np.array([0.0, 6.0, 0.8]))
    cams = [Camera(K, R, tt, w, h)] * n
    J1 = model.joints(phase, alpha, xy, heading)
    J = scale_about_ground(J1, xy, s_true)
    body = crown_body(s_true)
    J = J - lowest_point(body, J)[:, None, None] * np.array([0.0, 0.0, 1.0])   # her feet on the ground
    bg = rng.integers(60, 200, (h, w, 3)).astype(np.uint8)
    bg = np.repeat(np.repeat(bg[::8, ::8], 8, 0), 8, 1)[:h, :w]
    frames = np.repeat(bg[None], n, 0).copy()
    for k in range(n):
        m = render_silhouette(body.segments(J[k]), body.radii, cams[k], shape=(h, w))
        frames[k][m] = (30, 140, 220)
    return model, phase, alpha, xy, heading, cams, frames, np.repeat(bg[None], n, 0), J1


def test_scale_and_depth_from_the_ground_contact():
    s_true = 1.1
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(s_true)
    n = len(phase)
    e = np.array([0.0, 1.0])                       # the line of sight (the camera looks along +y)
    far = xy + 0.3 * e                             # the detections put the person 30 cm too far
    J_far = model.joints(phase, alpha, far, heading)
    res = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True)
    assert res.success and res.measured.sum() >= n - 2
    assert res.body_scale == pytest.approx(s_true, abs=0.02)
    before = np.linalg.norm(far - xy, axis=1)
    err = np.linalg.norm(res.root_xy - xy, axis=1)     # moved along each frame's ray back to the person
    assert np.median(err) < 0.045 and np.median(err) < 0.15 * np.median(before), err   # 30 cm -> ~3 cm (half a pixel)



def test_a_given_scale_places_only_the_depth():
    """``body_scale`` given (another chain of the same person measured it): the clip's scale is that one,
    and each frame's depth is placed at it — the measured scale gives the measured placement; one 4 %
    larger is used as given (the depth barely moves: the body scales about its ground point, so its
    feet stay nearly where they were, 3 mm here)."""
    s_true = 1.1
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(s_true)
    n = len(phase)
    far = xy + 0.3 * np.array([0.0, 1.0])
    J_far = model.joints(phase, alpha, far, heading)
    free = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True)
    given = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True,
                        body_scale=free.body_scale)
    assert given.success and given.body_scale == free.body_scale
    np.testing.assert_allclose(given.shift, free.shift, atol=1e-9)
    off = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True,
                      body_scale=free.body_scale * 1.04)
    assert off.body_scale == pytest.approx(free.body_scale * 1.04)
    assert np.isfinite(off.sigma).sum() >= n - 2          # each frame's own scale still agrees (scale_tol)
    assert 1e-3 < np.median(np.abs(off.shift - free.shift)) < 0.02

def test_standard_size_without_a_scale_estimate_and_the_prior():
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(1.0)
    n = len(phase)
    res = place_poses(J1, xy, np.ones(n, bool), cams, frames, bgs, standard_body, True)
    assert res.body_scale == pytest.approx(1.0, abs=0.02)
    assert np.abs(res.shift).max() < 0.04
    fixed = place_poses(J1, xy, np.ones(n, bool), cams, frames, bgs, standard_body, False,
                        PlacementSettings(scale="fixed", fixed_scale=1.0))
    assert fixed.body_scale == 1.0 and np.ptp(fixed.shift) == 0.0       # golf: one shift for the clip


def test_unmeasurable_frames_keep_the_poses():
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(1.0, n=8)
    res = place_poses(J1, xy, np.ones(8, bool), cams, bgs, bgs, standard_body, True)   # no person in the frames
    assert not res.success and res.body_scale == 1.0 and not res.shift.any()
    assert "min_frames" in res.message


def test_foreground_and_extremes():
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(1.0, n=2)
    m = foreground_mask(frames[0], bgs[0])
    rows = np.flatnonzero(m.any(axis=1))
    J0 = J1[0] - lowest_point(standard_body(), J1[:1])[0] * np.array([0.0, 0.0, 1.0])   # standing on z = 0
    p = frame_extremes(standard_body(), J0, cams[0])
    assert p["ok"] and abs(rows[-1] + 0.5 - p["bottom"]) < 1.5
    assert abs(rows[0] - 0.5 - p["top"]) < 1.5          # the rendered crown body's top is the crown


def test_depth_anchor_term_holds_depth_only():
    target = np.array([[0.0, 5.0], [0.1, 5.0]])
    e = np.array([[0.0, 1.0], [0.0, 1.0]])
    term = DepthAnchorTerm(target, e, sigma=0.1)
    J = np.zeros((2, 31, 3))
    J[:, 0, :2] = target
    assert term(J) == 0.0
    J2 = J.copy()
    J2[:, 0, 0] += 0.5                          # across the line of sight: free
    assert term(J2) == 0.0
    J3 = J.copy()
    J3[:, 0, 1] += 0.1                          # one sigma deeper in both frames
    assert term(J3) == pytest.approx(1.0)
    both = SumTerm(term, lambda j: 2.0)
    assert both(J3) == pytest.approx(3.0) and not both.uses_phase
    with pytest.raises(ValueError, match="sigma"):
        DepthAnchorTerm(target, e, 0.0)


def test_depth_anchor_per_frame_sigma_and_the_window_terms():
    target = np.array([[0.0, 5.0], [0.1, 5.0]])
    e = np.array([[0.0, 1.0], [0.0, 1.0]])
    J = np.zeros((2, 31, 3))
    J[:, 0, :2] = target
    J[:, 0, 1] += 0.1
    assert DepthAnchorTerm(target, e, np.array([0.1, np.inf]))(J) == pytest.approx(0.5)   # frame 1 is free
    # the refiner's window terms add the anchor only when the poses were placed
    from types import SimpleNamespace
    from keypose_flow.feet import WindowFootTerms
    model = load_shipped("walking")
    n = 6
    init = SimpleNamespace(phase=np.linspace(0, 0.3, n), alpha=np.zeros((n, model.n_components)),
                           root_xy=np.stack([np.zeros(n), np.full(n, 5.0)], -1), heading=np.zeros(n),
                           valid=np.ones(n, bool))
    settings = SimpleNamespace(foot_contact=False, foot_labels="phase", depth_sigma=0.08)
    centres = np.zeros((n, 3))
    assert WindowFootTerms(model, init, 25.0, settings).window(0, n - 1) is None
    terms = WindowFootTerms(model, init, 25.0, settings, 1.0, centres, np.full(n, 0.0))
    term = terms.window(0, n - 1)
    J0 = model.joints(init.phase, init.alpha, init.root_xy, init.heading)
    assert term(J0) == pytest.approx(0.0, abs=1e-9)
    J1 = J0 + np.array([0.0, 0.08, 0.0])                # one sigma deeper in every frame
    assert term(J1) == pytest.approx(0.5 * n, rel=1e-3)
    J2 = J0 + np.array([0.3, 0.0, 0.0])                 # across the line of sight: nearly free
    assert term(J2) < 0.05 * term(J1)
    part = terms.window(1, 3)                           # a window inside the track: its own frames
    assert part(J1[1:4]) == pytest.approx(0.5 * 3, rel=1e-3)
    free = WindowFootTerms(model, init, 25.0, settings, 1.0, centres, np.full(n, np.inf))
    assert free.window(0, n - 1) is None                # nothing placed: no anchor


def test_planted_heights_scale_with_the_body():
    """A body 15 % larger plants its ankles and balls 15 % higher: the window terms use the scaled
    clearances."""
    from types import SimpleNamespace
    from keypose_flow.feet import CLEARANCE, WindowFootTerms
    from keypose_flow.refine.poses import body_joints
    model = load_shipped("walking")
    n = 28
    init = SimpleNamespace(phase=np.mod(np.arange(n) / 27.0, 1.0), alpha=np.tile(model.train_coeffs[0], (n, 1)),
                           root_xy=np.stack([np.arange(n) * 0.05, np.zeros(n)], -1), heading=np.zeros(n),
                           valid=np.ones(n, bool))
    settings = SimpleNamespace(foot_contact=True, foot_labels="init", depth_sigma=0.0, foot_sigma_height=0.02,
                               foot_sigma_speed=1e3)          # the planted heights only
    s = 1.15
    J = body_joints(model, init.phase, init.alpha, init.root_xy, init.heading, s)
    scaled = WindowFootTerms(model, init, 25.0, settings, body_scale=s)
    standard = WindowFootTerms(model, init, 25.0, settings, body_scale=1.0)
    np.testing.assert_allclose(scaled.clearance, s * CLEARANCE)
    np.testing.assert_allclose(scaled.window(0, n - 1)._c, np.tile(s * CLEARANCE, 2)[scaled.window(0, n - 1)._p])
    np.testing.assert_allclose(standard.clearance, CLEARANCE)
    # the planted points of the larger body, lowered to the standard clearances, cost less with them
    J_low = J - np.array([0.0, 0.0, (s - 1.0) * CLEARANCE[0]])
    assert scaled.window(0, n - 1)(J) < scaled.window(0, n - 1)(J_low)


def test_a_body_the_model_sinks_into_the_ground_is_measured_standing_on_it():
    """The motion model's root height can put the body's feet 1-5 cm below z = 0 (the default scene:
    4.5 cm); the person's feet are on the ground. Predicted with the body as it is, the bottom lies below
    the person's and the body is placed too far; standing on z = 0, it is placed right and at her size."""
    s_true = 1.1
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(s_true)
    n = len(phase)
    on_ground = J1 - lowest_point(standard_body(), J1)[:, None, None] * np.array([0.0, 0.0, 1.0])
    sunk = on_ground - np.array([0.0, 0.0, 0.045])
    assert np.median(lowest_point(standard_body(), sunk)) < -0.04
    valid = np.ones(n, bool)
    res = place_poses(sunk, xy, valid, cams, frames, bgs, standard_body, True)
    old = place_poses(sunk, xy, valid, cams, frames, bgs, standard_body, True,
                      PlacementSettings(stand_on_ground=False))
    err = np.median(np.abs(res.root_xy[:, 1] - xy[:, 1]))
    old_err = np.median(np.abs(old.root_xy[:, 1] - xy[:, 1]))
    assert err < 0.045 and old_err > 0.08 and old_err > 2 * err, (err, old_err)
    assert res.body_scale == pytest.approx(s_true, abs=0.02)


def test_frames_without_a_ground_contact_take_their_neighbours_shift():
    from keypose_flow.placement.contact import _fill_unplaced
    inf = np.inf
    shift = np.array([0.0, 0.2, 0.2, 0.0, 0.0, 0.0, 0.4, 0.0])
    sigma = np.array([inf, 0.05, 0.05, inf, inf, inf, 0.1, inf])
    valid = np.array([True, True, True, True, True, True, True, False])
    s, sg, n = _fill_unplaced(shift, sigma, valid, drift=0.01)
    assert n == 4                                          # frames 0, 3, 4, 5 (7 is not valid)
    assert s[0] == pytest.approx(0.2)                      # before the first placed frame: held
    assert s[3:6] == pytest.approx([0.25, 0.3, 0.35])      # between two placed frames: linear in time
    assert s[7] == 0.0 and sg[7] == inf                    # not valid: untouched
    assert s[1] == 0.2 and sg[1] == 0.05 and s[6] == 0.4   # placed frames: untouched
    # the uncertainty is the nearest placed frame's, grown with the distance to it
    assert sg[0] == pytest.approx(np.hypot(0.05, 0.01))
    assert sg[3] == pytest.approx(np.hypot(0.05, 0.01))
    assert sg[4] == pytest.approx(np.hypot(0.05, 0.02))    # a tie between frames 2 and 6: the earlier one
    assert sg[5] == pytest.approx(np.hypot(0.1, 0.01))
    # nothing placed: nothing filled
    s2, sg2, n2 = _fill_unplaced(np.zeros(4), np.full(4, inf), np.ones(4, bool), 0.01)
    assert n2 == 0 and np.isinf(sg2).all() and not s2.any()


def test_unmeasurable_frames_of_a_placed_clip_are_filled_and_anchored():
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(1.1, n=40)
    n = len(phase)
    far = xy + np.array([0.0, 0.3])                # 30 cm too far along the line of sight
    J_far = model.joints(phase, alpha, far, heading)
    frames = frames.copy()
    frames[-15:] = bgs[-15:]                       # the person not visible in the last 15 frames
    off = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True,
                      settings=PlacementSettings(fill_unplaced=False))
    gap = np.isinf(off.sigma)                      # no measured frame within smooth_frames / 2
    assert gap[-3:].all() and not off.shift[gap].any()
    res = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True)   # the default
    assert res.success and np.isfinite(res.sigma).all()
    last = np.flatnonzero(~gap)[-1]
    assert res.shift[gap] == pytest.approx(np.full(gap.sum(), res.shift[last]))
    assert (np.diff(res.sigma[last:]) > 0).all()   # growing with the distance to the last placed frame
    assert np.abs(res.root_xy[gap, 1] - xy[gap, 1]).max() < 0.08
    assert np.array_equal(res.shift[~gap], off.shift[~gap])


def _with_clutter_above_the_head(frames, cams, J, body, frames_idx, rise=14, half_width=40):
    """Paint a box (an upright object the background does not hold) from ``rise`` pixels above the head's
    top down to the shoulders, ``half_width`` pixels either side of the head, behind the person."""
    out = frames.copy()
    for k in frames_idx:
        pred = frame_extremes(body, J[k], cams[k])
        u = int(round(0.5 * (pred["top_cols"][0] + pred["top_cols"][1])))
        v0 = int(round(pred["top"])) - rise
        person = np.any(out[k] != frames[k], -1) | np.all(out[k] == (30, 140, 220), -1)
        box = np.zeros(out[k].shape[:2], bool)
        box[max(v0, 0):int(round(pred["top"] + 0.2 * pred["height"])), max(u - half_width, 0):u + half_width] = True
        out[k][box & ~person] = (200, 40, 40)
    return out


def test_a_top_with_clutter_beside_the_head_gives_no_scale():
    """Clutter standing higher than the head and wider than it (an upright box the ground-plane mosaic
    smears) on most frames: its top taken as hers makes her 15-20 % too tall; with ``max_beside`` those
    tops are left out and the scale comes from the clean frames, the cluttered ones still give a depth."""
    from keypose_flow.placement.contact import beside_fraction
    s_true = 1.1
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(s_true, n=30)
    n = len(phase)
    J = scale_about_ground(J1, xy, s_true)
    J = J - lowest_point(crown_body(s_true), J)[:, None, None] * np.array([0.0, 0.0, 1.0])
    cluttered = np.arange(n) % 3 != 0                           # 20 of 30 frames
    frames_c = _with_clutter_above_the_head(frames, cams, J, crown_body(s_true), np.flatnonzero(cluttered))
    plain = place_poses(J1, xy, np.ones(n, bool), cams, frames_c, bgs, standard_body, True)
    assert plain.body_scale > s_true + 0.08                     # the box's top taken for hers
    res = place_poses(J1, xy, np.ones(n, bool), cams, frames_c, bgs, standard_body, True,
                      PlacementSettings(max_beside=0.1))
    assert res.success and res.body_scale == pytest.approx(s_true, abs=0.03)
    assert res.details["n_cluttered_top"] == cluttered.sum()
    assert np.nanmax(res.details["beside"][~cluttered]) <= 0.1 < np.nanmin(res.details["beside"][cluttered])
    assert np.isfinite(res.details["depth"][cluttered]).all()  # the cluttered frames still give a depth
    assert np.median(np.abs(res.root_xy[:, 1] - xy[:, 1])) < 0.05
    # the measure itself: nothing beside a lone head, full beside a wide box, one side only is no clutter
    m = np.zeros((60, 80), bool)
    m[20:60, 35:45] = True                                      # the head and the body below it
    assert beside_fraction(m, 20.0, (35.0, 44.0)) == 0.0
    box = m.copy()
    box[10:40, 10:70] = True
    assert beside_fraction(box, 10.0, (35.0, 44.0)) == 1.0
    one = m.copy()
    one[10:40, 10:35] = True
    assert beside_fraction(one, 20.0, (35.0, 44.0)) == 0.0
    assert np.isnan(beside_fraction(np.zeros((60, 80), bool), 20.0, (35.0, 44.0)))


def test_robust_shift_follows_the_measurements_and_leaves_a_gap_to_the_clip():
    from keypose_flow.placement.contact import robust_shift
    rng = np.random.default_rng(4)
    T = 100
    valid = np.ones(T, bool)
    d = np.full(T, np.nan)
    d[:40] = 0.3 + 0.01 * rng.standard_normal(40)               # measured frames
    d[20] = 2.0                                                  # one bad contact among them
    s, sg, sn = robust_shift(d, valid, 25.0)
    good = np.r_[0:20, 21:40]
    assert s[good] == pytest.approx(np.full(39, 0.3), abs=0.03)
    assert abs(s[20] - 0.3) < 0.05                               # the bad one (1.7 m off) is outweighed (Huber)
    assert sg[:40].max() < 0.1 and sn < 0.05
    # far from every measurement: the clip-wide part (shrunk towards 0 by its prior), loosely held
    assert 0.0 < s[-1] < s[39] and sg[-1] > 2 * sg[39]
    assert (np.diff(sg[40:]) > 0).all()                          # ever looser away from the measurements
    # an invalid frame gets nothing; no measurement at all gives nothing
    v2 = valid.copy()
    v2[50] = False
    s2, sg2, _ = robust_shift(d, v2, 25.0)
    assert s2[50] == 0.0 and np.isinf(sg2[50])
    s3, sg3, sn3 = robust_shift(np.full(T, np.nan), valid, 25.0)
    assert not s3.any() and np.isinf(sg3).all() and np.isnan(sn3)
    with pytest.raises(ValueError, match="robust_shift"):
        robust_shift(d[:10], valid, 25.0)


def test_robust_smoother_places_a_clip_like_the_median():
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(1.1, n=30)
    n = len(phase)
    far = xy + np.array([0.0, 0.3])
    J_far = model.joints(phase, alpha, far, heading)
    res = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True,
                      PlacementSettings(smoother="robust"))
    assert res.success and np.isfinite(res.sigma).all()
    assert np.median(np.abs(res.root_xy[:, 1] - xy[:, 1])) < 0.045


def test_min_near_fills_the_frames_whose_window_holds_few_measurements():
    """A frame whose running-median window holds fewer than ``min_near`` measured frames (the gap's edge)
    is filled from the frames that hold enough, instead of taking the median of the few at the edge."""
    model, phase, alpha, xy, heading, cams, frames, bgs, J1 = scene(1.1, n=40)
    n = len(phase)
    far = xy + np.array([0.0, 0.3])
    J_far = model.joints(phase, alpha, far, heading)
    frames = frames.copy()
    frames[-15:] = bgs[-15:]                       # the person not visible in the last 15 frames
    three = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True)
    ten = place_poses(J_far, far, np.ones(n, bool), cams, frames, bgs, standard_body, True,
                      PlacementSettings(min_near=10))
    measured = np.isfinite(three.details["depth"])
    assert measured[:25].sum() >= 20 and not measured[25:].any()
    # smooth_frames 25: frame t's window is t-12 .. t+12
    count = np.array([measured[max(t - 12, 0):t + 13].sum() for t in range(n)])
    assert three.details["n_filled"] == (count < 3).sum() and (count[-5:] < 3).all()
    assert ten.details["n_filled"] == (count < 10).sum() > three.details["n_filled"]
    own = np.flatnonzero(count >= 10)
    edge = own[-1]                                 # the last frame placed from its own window
    assert ten.shift[edge + 1:] == pytest.approx(np.full(n - edge - 1, ten.shift[edge]))
    assert np.array_equal(ten.shift[own], three.shift[own])
