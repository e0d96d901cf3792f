"""image_evidence: a whole sequence scored with the objective's image terms."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.refine.appearance import part_histograms, quantise
from keypose_flow.refine.edges import EdgeMaps
from keypose_flow.refine.evidence import EvidenceSettings, image_evidence
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import Objective
from keypose_flow.refine.parametrisation import WalkingParametrisation
from tests.refine.toy_scene import toy_scene


@pytest.fixture(scope="module")
def toy():
    model, frames, bgs, cams, truth, labels = toy_scene(n=20)
    q = quantise(frames[[0, 19]], 8, "hsv")
    hist, bh = part_histograms(q, labels[[0, 19]], 13, 8, "hsv")
    return model, frames, bgs, cams, truth, hist, bh


def test_evidence_is_the_objectives_image_terms(toy):
    model, frames, bgs, cams, truth, hist, bh = toy
    s = EvidenceSettings(edge_weight=3.0, chunk=7)                # chunks must not change anything
    ev = image_evidence(truth["joints"], frames, cams, standard_body(), hist, "hsv", bh, bgs, settings=s)
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, stride=s.stride)
    par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"])
    obj = Objective(model, standard_body(), par, cams, L, edges=EdgeMaps(frames, s.stride, s, bgs),
                    edge_weight=3.0)
    ev2 = image_evidence(truth["joints"], frames, cams, standard_body(), hist, "hsv", bh, bgs, settings=s,
                         body_pixels=obj.body_pixels, rest_joints=truth["joints"][0])
    t = obj.terms(obj.param.x0)
    assert ev2.likelihood.sum() == pytest.approx(t["likelihood"], abs=1e-6)
    assert ev2.edge.sum() == pytest.approx(t["edge"], abs=1e-6)
    assert ev.per_frame.shape == (20,) and ev.total == pytest.approx(ev.per_frame.sum())
    assert ev.body_pixels == pytest.approx(obj.body_pixels, rel=0.05)


def test_truth_beats_a_shifted_sequence_and_invalid_frames_are_skipped(toy):
    model, frames, bgs, cams, truth, hist, bh = toy
    valid = np.ones(20, bool)
    valid[[3, 11]] = False
    ev = image_evidence(truth["joints"], frames, cams, standard_body(), hist, "hsv", bh, bgs, valid=valid)
    moved = truth["joints"] + [0.12, 0.0, 0.0]
    ev_m = image_evidence(moved, frames, cams, standard_body(), hist, "hsv", bh, bgs, valid=valid,
                          body_pixels=ev.body_pixels)
    assert ev.n_valid == 18 and np.isnan(ev.per_frame[[3, 11]]).all()
    assert ev.total < ev_m.total
    assert np.nanmean(ev.edge_cost) < np.nanmean(ev_m.edge_cost)
    colour_only = image_evidence(truth["joints"], frames, cams, standard_body(), hist, "hsv", bh, bgs,
                                 valid=valid, settings=EvidenceSettings(edge_weight=0.0))
    np.testing.assert_allclose(colour_only.likelihood, ev.likelihood)
    assert np.all(colour_only.edge[valid] == 0)


def test_misuse_raises(toy):
    model, frames, bgs, cams, truth, hist, bh = toy
    with pytest.raises(ValueError, match="image_evidence"):
        image_evidence(truth["joints"][:5], frames, cams, standard_body(), hist, "hsv", bh, bgs)
