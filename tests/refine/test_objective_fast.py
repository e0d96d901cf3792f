"""The objective's fast paths against independent slow ones: the batched motion model + forward
kinematics, the packed rendering and the one-gather likelihood must give the values of the model's
bone-by-bone kinematics, one label buffer per frame and one gain per frame; the edge term's contour
search among the body pixels must find what a scan of the whole canvas finds."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.refine.appearance import part_histograms, quantise
from keypose_flow.refine.edges import EdgeMaps, EdgeSettings, edge_costs
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import Objective
from keypose_flow.refine.parametrisation import WalkingParametrisation
from keypose_flow.refine.poses import scale_about_ground
from keypose_flow.render.parts import capsule_outlines, project_parts_many, render_labels_many
from tests.refine.toy_scene import toy_scene


@pytest.fixture(scope="module")
def toy():
    model, frames, bgs, cams, truth, labels = toy_scene(n=16)
    q = quantise(frames[[0, 15]], 8, "hsv")
    hist, bh = part_histograms(q, labels[[0, 15]], 13, 8, "hsv")
    return model, frames, bgs, cams, truth, hist, bh


def objective(toy, edge_weight=0.0, body_scale=1.0):
    model, frames, bgs, cams, truth, hist, bh = toy
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, stride=2)
    par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"],
                                 body_scale=body_scale)
    edges = EdgeMaps(frames, 2, EdgeSettings(), bgs) if edge_weight > 0 else None
    return Objective(model, standard_body(), par, cams, L, lam=2.0, edges=edges, edge_weight=edge_weight)


def points(obj, n, seed, spread=1.0):
    rng = np.random.default_rng(seed)
    return obj.param.x0 + rng.normal(size=(n, obj.param.size)) * spread * obj.param.scale(obj.model.eigenvalues)


def per_frame_reference(obj, x) -> float:
    """L(x) without the edge term the slow way: ``MotionModel.joints`` (bone by bone), one label buffer
    and one ``fillConvexPoly`` per part and frame (``render_labels_many``), one ``PixelLikelihood.gain``
    per frame."""
    mo = obj.param.decode(x)
    joints = scale_about_ground(obj.model.joints(mo.phase, mo.alpha, mo.root_xy, mo.heading), mo.root_xy,
                                obj.body_scale)
    seg = np.einsum("pkb,tbi->tpki", np.asarray(obj.body.weights, float), joints)
    uv, r, depth = project_parts_many(seg, obj.radii, obj.KR, obj.Kt, obj.focal)
    gain = sum(obj.likelihood.gain(t, lab, off) for t, (lab, off)
               in enumerate(render_labels_many(capsule_outlines(uv, r, obj.n_arc), depth, obj.likelihood.shape))
               if lab.size)
    t = obj.prior_terms(x, mo)
    return t["prior"] + t["heading"] + t["state"] - gain / obj.body_pixels


@pytest.mark.parametrize("body_scale", [1.0, 1.08])
def test_population_values_equal_the_per_frame_path(toy, body_scale):
    obj = objective(toy, body_scale=body_scale)
    X = points(obj, 9, 4)
    X[2, obj.param.layout.start_xy] += 30.0          # a member whose body leaves the image
    X[2, obj.param.layout.end_xy] += 30.0
    ref = np.array([per_frame_reference(obj, x) for x in X])
    assert np.ptp(ref) > 1.0                          # the points differ: a wrong fast path would show
    np.testing.assert_allclose(obj.values(X), ref, atol=1e-9, rtol=0)
    np.testing.assert_allclose([obj(x) for x in X[:3]], ref[:3], atol=1e-9, rtol=0)


def test_contours_among_the_body_pixels_equal_the_canvas_scan(toy):
    obj = objective(toy, edge_weight=2.0)
    X = points(obj, 6, 5, 0.5)
    n = obj.param.n
    mos = [obj.param.decode(x) for x in X]
    joints = np.concatenate([obj.joints(x) for x in X])
    frame = np.tile(np.arange(n), len(X))
    packed, uv, _ = obj.image.render(joints, frame)
    full, count = edge_costs(packed, frame, obj.image.edges, uv)
    fast, count2 = edge_costs(packed, frame, obj.image.edges, uv, nz=packed.body_nonzero())
    assert count.sum() > 100 and len(mos) == len(X)
    np.testing.assert_array_equal(count2, count)
    np.testing.assert_array_equal(fast, full)
