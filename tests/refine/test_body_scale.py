"""The body scale (Poses.body_scale): poses, parametrisations and the objective pose and render the body
at the person's size."""
import numpy as np
import pytest

from keypose_flow.artefacts import Poses
from keypose_flow.body import standard_body
from keypose_flow.mocap.kinematics import forward_kinematics
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.appearance import part_histograms, quantise
from keypose_flow.refine.cameras import stack_projections
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import Objective
from keypose_flow.refine.parametrisation import GolfParametrisation, WalkingParametrisation
from keypose_flow.refine.poses import poses_artefact, reference_root_xy, scale_about_ground
from keypose_flow.render.parts import capsule_outlines, project_parts_many, render_labels_many
from tests.refine.toy_scene import PART_COLOURS, toy_scene


@pytest.fixture(scope="module")
def walking():
    return load_shipped("walking")


def _motion(model, n=12):
    phase = np.linspace(0.0, 0.9, n)
    alpha = np.tile(model.train_coeffs[0], (n, 1))
    root_xy = np.stack([np.linspace(0, 1.2, n), np.linspace(0, 0.3, n)], -1)
    heading = np.full(n, 0.25)
    return phase, alpha, root_xy, heading


def test_poses_artefact_at_a_scale_is_the_scaled_skeleton(walking):
    phase, alpha, root_xy, heading = _motion(walking)
    p1 = poses_artefact(walking, phase, alpha, root_xy, heading, np.ones(len(phase), bool))
    s = 1.12
    ps = poses_artefact(walking, phase, alpha, root_xy, heading, np.ones(len(phase), bool), body_scale=s)
    assert p1["body_scale"] == 1.0 and ps["body_scale"] == s
    # the rotations drive the scaled skeleton from root_pos to the joints (what BVH export relies on)
    J = forward_kinematics(walking.skeleton.scaled(s), ps["root_pos"], ps["rotations"])[0]
    np.testing.assert_allclose(J, ps["joints"], atol=1e-9)
    # about the ground reference point: heights times s, horizontal offsets from root_xy times s
    np.testing.assert_allclose(ps["joints"][..., 2], s * p1["joints"][..., 2], atol=1e-9)
    np.testing.assert_allclose(ps["joints"][..., :2] - root_xy[:, None], s * (p1["joints"][..., :2] - root_xy[:, None]),
                               atol=1e-9)
    np.testing.assert_allclose(ps["joints"], scale_about_ground(p1["joints"], root_xy, s), atol=1e-9)
    np.testing.assert_allclose(ps["markers"][..., 2], s * p1["markers"][..., 2], atol=1e-9)
    # the ground reference point is recovered from the scaled root
    back = reference_root_xy(walking, phase, alpha, ps["root_pos"], heading, body_scale=s)
    np.testing.assert_allclose(back, root_xy, atol=1e-9)
    assert np.abs(reference_root_xy(walking, phase, alpha, ps["root_pos"], heading) - root_xy).max() > 1e-4


def test_poses_view_defaults_to_the_standard_body_and_rejects_bad_scales(walking):
    phase, alpha, root_xy, heading = _motion(walking, 4)
    art = poses_artefact(walking, phase, alpha, root_xy, heading, np.ones(4, bool), body_scale=0.9)
    assert Poses.from_artefact(art).body_scale == 0.9
    old = {k: v for k, v in art.items() if k != "body_scale"}      # an artefact from before the field
    assert Poses.from_artefact(old).body_scale == 1.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="body_scale"):
            Poses.from_artefact(dict(art, body_scale=bad))
    with pytest.raises(ValueError, match="positive"):
        poses_artefact(walking, phase, alpha, root_xy, heading, np.ones(4, bool), body_scale=0.0)


def test_parametrisations_pass_the_scale_on(walking):
    phase, alpha, root_xy, heading = _motion(walking, 6)
    w = WalkingParametrisation(phase, alpha, root_xy, heading, body_scale=1.07)
    g = GolfParametrisation(phase, alpha, root_xy, heading, body_scale=0.93)
    assert w.decode(w.x0).body_scale == 1.07 and g.decode(g.x0).body_scale == 0.93
    assert WalkingParametrisation(phase, alpha, root_xy, heading).decode(w.x0).body_scale == 1.0
    with pytest.raises(ValueError, match="WalkingParametrisation"):
        WalkingParametrisation(phase, alpha, root_xy, heading, body_scale=-2)


def _scaled_toy(scale, n=12):
    """The toy walker's video re-rendered with a body ``scale`` times the standard size."""
    model, frames, bgs, cams, truth, _ = toy_scene(n=n)
    J = scale_about_ground(truth["joints"], truth["root_xy"], scale)
    body = standard_body(scale)
    KR, Kt, _ = stack_projections(cams)
    f = np.array([c.K[0, 0] for c in cams])
    uv, r, d = project_parts_many(body.segments(J), body.radii, KR, Kt, f)
    H, W = frames.shape[1:3]
    labels = np.zeros((n, H, W), np.uint8)
    for t, (lab, (u0, v0)) in enumerate(render_labels_many(capsule_outlines(uv, r), d, (H, W))):
        labels[t, v0:v0 + lab.shape[0], u0:u0 + lab.shape[1]] = lab
    out = bgs.copy()
    m = labels > 0
    out[m] = PART_COLOURS[labels[m] - 1]
    return model, out, bgs, cams, truth, labels


def test_objective_renders_at_the_scale_and_prefers_the_true_one():
    s_true = 1.15
    model, frames, bgs, cams, truth, labels = _scaled_toy(s_true)
    q = quantise(frames[[0, -1]], 8, "hsv")
    hist, bh = part_histograms(q, labels[[0, -1]], 13, 8, "hsv")
    lik = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, background_hist=bh, stride=2)

    def objective(s):
        par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"],
                                     body_scale=s)
        return Objective(model, standard_body(), par, cams, lik)

    o1, os_ = objective(1.0), objective(s_true)
    # the rendered body grows with the scale (area ~ s^2)
    a1 = sum(int((lab > 0).sum()) for lab, _ in o1.label_maps(o1.param.x0))
    a2 = sum(int((lab > 0).sum()) for lab, _ in os_.label_maps(os_.param.x0))
    assert a2 / a1 == pytest.approx(s_true ** 2, rel=0.12)
    np.testing.assert_allclose(os_.joints(os_.param.x0)[..., 2], s_true * o1.joints(o1.param.x0)[..., 2])
    # the video of the larger body is explained better at its own size than at the standard one
    lik_terms = {s: objective(s).terms(objective(s).param.x0)["likelihood"] for s in (0.9, 1.0, s_true, 1.3)}
    assert min(lik_terms, key=lik_terms.get) == s_true, lik_terms
