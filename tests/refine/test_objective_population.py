"""Population evaluation of the objective: one call for N points, the same values as N calls."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.batch_fk import model_joints_many
from keypose_flow.refine.edges import EdgeMaps, EdgeSettings
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import Objective
from keypose_flow.refine.parametrisation import WalkingParametrisation
from keypose_flow.refine.appearance import part_histograms, quantise
from keypose_flow.refine.windows import FixedParameters
from tests.refine.toy_scene import toy_scene


@pytest.mark.parametrize("activity", ["walking", "golf"])
def test_batched_forward_kinematics_equals_the_models(activity):
    m = load_shipped(activity)
    rng = np.random.default_rng(0)
    R = 200
    mu = rng.uniform(-0.3, 1.3, R)
    al = rng.normal(size=(R, m.n_components)) * np.sqrt(m.eigenvalues)
    xy, h = rng.normal(size=(R, 2)), rng.uniform(-4, 4, R)
    np.testing.assert_allclose(model_joints_many(m, mu, al, xy, h), m.joints(mu, al, xy, h), atol=1e-12, rtol=0)
    sk = m.skeleton.scaled(1.1)
    np.testing.assert_allclose(model_joints_many(m, mu, al, xy, h, sk), m.joints(mu, al, xy, h, sk), atol=1e-12,
                               rtol=0)


@pytest.fixture(scope="module")
def toy():
    model, frames, bgs, cams, truth, labels = toy_scene(n=16)
    q = quantise(frames[[0, 15]], 8, "hsv")
    hist, bh = part_histograms(q, labels[[0, 15]], 13, 8, "hsv")
    return model, frames, bgs, cams, truth, hist, bh


def objective(toy, edge_weight, body_scale=1.0):
    model, frames, bgs, cams, truth, hist, bh = toy
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, stride=2)
    par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"],
                                 body_scale=body_scale)
    edges = EdgeMaps(frames, 2, EdgeSettings(), bgs) if edge_weight > 0 else None
    return Objective(model, standard_body(), par, cams, L, lam=2.0, edges=edges, edge_weight=edge_weight)


@pytest.mark.parametrize("edge_weight, body_scale", [(0.0, 1.0), (3.0, 1.0), (3.0, 1.08)])
def test_population_equals_the_per_member_loop(toy, edge_weight, body_scale):
    obj = objective(toy, edge_weight, body_scale)
    rng = np.random.default_rng(1)
    X = obj.param.x0 + rng.normal(size=(12, obj.param.size)) * obj.param.scale(obj.model.eigenvalues)
    X[3, obj.param.layout.start_xy] += 40.0                 # a member far outside the image
    X[3, obj.param.layout.end_xy] += 40.0
    loop = np.array([obj(x) for x in X])
    pop = obj.values(X)
    np.testing.assert_allclose(pop, loop, atol=1e-9, rtol=0)
    assert obj.n_evals == 24
    terms = obj.terms_many(X)
    np.testing.assert_allclose(sum(terms.values()), loop, atol=1e-9, rtol=0)
    if edge_weight:
        assert np.all(terms["edge"] > 0) and np.all(terms["edge"] <= edge_weight * obj.param.n + 1e-12)
        assert terms["edge"][3] == pytest.approx(edge_weight * obj.param.n)   # nothing visible: cost 1
    else:
        assert np.all(terms["edge"] == 0)


def test_fixed_parameters_pass_populations_on(toy):
    obj = objective(toy, 3.0)
    free = np.ones(obj.param.size, bool)
    free[obj.param.layout.start] = False
    fun = FixedParameters(obj, obj.param.x0, free)
    rng = np.random.default_rng(2)
    Z = obj.param.x0[free] + rng.normal(size=(5, free.sum())) * 0.05
    np.testing.assert_allclose(fun.values(Z), [fun(z) for z in Z], atol=1e-9, rtol=0)


def test_the_edge_term_prefers_the_truth(toy):
    obj = objective(toy, 3.0)
    x = obj.param.x0
    shifted = x.copy()
    shifted[obj.param.layout.start_xy] += [0.15, 0.0]
    shifted[obj.param.layout.end_xy] += [0.15, 0.0]
    e = obj.terms_many(np.stack([x, shifted]))["edge"]
    assert e[0] < e[1]


def test_a_population_split_into_chunks_gives_the_same_values(toy):
    obj = objective(toy, 3.0)
    rng = np.random.default_rng(3)
    X = obj.param.x0 + rng.normal(size=(7, obj.param.size)) * 0.3 * obj.param.scale(obj.model.eigenvalues)
    whole = obj.values(X)
    obj.max_frames_per_call = 3 * obj.param.n          # chunks of 3 members
    np.testing.assert_allclose(obj.values(X), whole, atol=1e-9, rtol=0)


@pytest.mark.parametrize("activity", ["walking", "golf"])
def test_batched_forward_kinematics_with_shared_alpha_rows(activity):
    # a population: every member's frames share one α (the fast path tabulates each distinct α once)
    m = load_shipped(activity)
    rng = np.random.default_rng(3)
    members, n = 7, 20
    al = np.repeat(rng.normal(size=(members, m.n_components)) * np.sqrt(m.eigenvalues), n, axis=0)
    al[n:2 * n] = al[:n]                                   # two members with the same α
    R = members * n
    mu = rng.uniform(-0.3, 1.3, R)
    xy, h = rng.normal(size=(R, 2)), rng.uniform(-4, 4, R)
    np.testing.assert_allclose(model_joints_many(m, mu, al, xy, h), m.joints(mu, al, xy, h), atol=1e-12, rtol=0)
    np.testing.assert_allclose(model_joints_many(m, mu[:5], al[0], xy[:5], h[:5]),
                               m.joints(mu[:5], al[0], xy[:5], h[:5]), atol=1e-12, rtol=0)
