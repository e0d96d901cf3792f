import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.refine import refine
from keypose_flow.refine.appearance import part_histograms, quantise
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import Objective
from keypose_flow.refine.parametrisation import WalkingParametrisation
from tests.refine.toy_scene import toy_scene


@pytest.fixture(scope="module")
def toy():
    model, frames, bgs, cams, truth, labels = toy_scene(n=30)
    q = quantise(frames[[0, 29]], 8, "hsv")
    hist, bh = part_histograms(q, labels[[0, 29]], 13, 8, "hsv")
    return model, frames, bgs, cams, truth, hist, bh


def make(toy, init, with_bg=True, lam=0.0, stride=2):
    model, frames, bgs, cams, truth, hist, bh = toy
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs if with_bg else None, background_hist=bh,
                        stride=stride)
    par = WalkingParametrisation(init["phase"], init["alpha"], init["root_xy"], init["heading"])
    return Objective(model, standard_body(), par, cams, L, lam=lam)


def perturbed(truth):
    return dict(phase=np.mod(truth["phase"] + 0.05, 1), alpha=truth["alpha"] * 0,
                root_xy=truth["root_xy"] + [0.12, -0.08], heading=truth["heading"] + 0.3)


def test_truth_scores_better_than_perturbations(toy):
    truth = toy[4]
    obj = make(toy, truth)
    x = obj.param.x0
    base = obj(x)
    for i, d in [(0, 0.05), (1, 1.0), (4, 0.1), (6, 0.3)]:
        y = x.copy()
        y[i] += d
        assert obj(y) > base, f"parameter {i} moved by {d} should cost"
    assert obj.n_evals == 5
    assert set(obj.terms(x)) == {"prior", "likelihood", "heading", "state", "feet", "edge"}


def test_nelder_mead_refinement_lowers_joint_error(toy):
    truth = toy[4]
    obj = make(toy, perturbed(truth), lam=2.0)
    err = lambda x: np.linalg.norm(obj.joints(x) - truth["joints"], axis=-1).mean()
    r = refine(obj, obj.param.x0, method="nelder_mead", scale=obj.param.scale(toy[0].eigenvalues),
               maxfev=300)
    assert r.fun < r.trace[0]
    assert err(r.x) < 0.6 * err(obj.param.x0)


def test_objective_misuse(toy):
    model, frames, bgs, cams, truth, hist, bh = toy
    L = PixelLikelihood(frames[:5], hist, "hsv", backgrounds=bgs[:5])
    par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"])
    with pytest.raises(ValueError, match="same frames"):
        Objective(model, standard_body(), par, cams, L)


def test_foot_term_is_added(toy):
    truth = toy[4]
    obj = make(toy, truth)
    x = obj.param.x0
    base = obj(x)
    seen = []

    def feet(joints):
        seen.append(joints.shape)
        return 7.5 + float(joints[:, 0, 2].sum()) * 0.0

    obj.feet = feet
    t = obj.terms(x)
    assert t["feet"] == 7.5 and seen[-1] == (obj.param.n,) + truth["joints"].shape[1:]
    assert obj(x) == pytest.approx(base + 7.5)
