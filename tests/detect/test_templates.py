"""The template bank of the shipped motion models: views, scales, anchors, weights, artefact."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.artefacts import Scene
from keypose_flow.body import standard_body
from keypose_flow.detect.templates import BankConfig, TemplateBank, build_bank, template_sizes
from keypose_flow.engine.stage import Context
from keypose_flow.motion_model import load_shipped
from keypose_flow_plugins.templates.spatiotemporal import SpatioTemporalTemplates


def test_template_sizes_are_the_papers():
    s = template_sizes()
    assert s[0].tolist() == [52, 64] and s[-1].tolist() == [92, 113] and len(s) == 7
    assert np.allclose(s[1:, 1] / s[:-1, 1], 1.1, atol=0.02)


@pytest.fixture(scope="module")
def walking_bank():
    return build_bank(load_shipped("walking"), standard_body(),
                      BankConfig(n_samples=2, n_variations=3, n_clutter=2), 0)


def test_bank_covers_views_scales_samples(walking_bank):
    b = walking_bank
    assert len(b) == 6 * 7 * 2 * len(b.key_names)
    assert sorted(np.unique(np.round(np.rad2deg(b.view_angle))).tolist()) == \
        [-135, -90, -45, 45, 90, 135]
    assert len(np.unique(b.sample)) == 2 and b.alpha.shape == (len(b), 5)
    assert b.joints.shape == (len(b), 31, 3)
    # three silhouettes per template, all slots present
    slots = b.points.channel // b.n_bins
    assert set(np.unique(slots).tolist()) == {0, 1, 2}


def test_template_height_and_anchor(walking_bank):
    b = walking_bank
    for s in (0, 6):
        i = np.flatnonzero((b.scale == s) & (np.round(np.rad2deg(b.view_angle)) == 90))[0]
        lo, hi = b.points.start[i], b.points.start[i + 1]
        dy = b.points.dy[lo:hi]
        h = dy.max() - dy.min()
        # a walker (head to foot) fills 85-100 % of the window height
        assert 0.8 * b.height_px[i] < h < 1.05 * b.height_px[i]
        # the ground anchor lies at the feet: the lowest contour point is near it
        assert -4 <= dy.max() <= 6


def test_learned_weights_are_normalised_and_not_uniform(walking_bank):
    p = walking_bank.points
    tot = np.add.reduceat(p.weight.astype(float), p.start[:-1])
    np.testing.assert_allclose(tot, 1.0, rtol=1e-5)
    u = walking_bank.with_weights("uniform").points.weight
    assert np.abs(p.weight - u).max() > 1e-3


def test_templates_stage_round_trips():
    st = SpatioTemporalTemplates()
    params = st.Params(n_samples=1, n_scales=2, n_variations=2, views="six")
    out = st.run({"motion_model": load_shipped("golf").to_artefact()}, params, Context("t"))
    bank = TemplateBank.from_artefact(out["templates"])
    assert bank.key_names == ("address", "top", "finish") and len(bank) == 3 * 6 * 2
    assert out["templates"]["weights"] == "bayesian"


def test_activity_detectors_check_the_model_and_run():
    from keypose_flow_plugins.detector.golf_chamfer import GolfChamfer
    from keypose_flow_plugins.detector.walking_chamfer import WalkingChamfer
    rng = np.random.default_rng(0)
    scene = Scene.of_frames(rng.integers(0, 255, (3, 120, 160, 3)).astype(np.uint8)).to_artefact()
    walk = WalkingChamfer()
    p = walk.Params(n_scales=1, n_samples=1, n_variations=2)
    with pytest.raises(ValueError, match="detector/golf_chamfer"):
        walk.run({"scene": scene, "motion_model": load_shipped("golf").to_artefact()}, p,
                 Context("w"))
    out = walk.run({"scene": scene, "motion_model": load_shipped("walking").to_artefact()}, p,
                   Context("w"))["hypotheses"]
    assert list(out["key_names"]) == ["left_front"] and out["n_frames"] == 3
    # the defaults follow the model's activity: eight views and every key posture for golf
    assert GolfChamfer.Params().views == "activity" and GolfChamfer.Params().keys == []
    assert BankConfig().view_angles_for("golf") == tuple(np.deg2rad([-135, -90, -45, 0, 45, 90, 135, 180]).tolist())
    assert BankConfig().view_angles_for("walking") == tuple(np.deg2rad([-135, -90, -45, 45, 90, 135]).tolist())
    golf = GolfChamfer().run({"scene": scene, "motion_model": load_shipped("golf").to_artefact()},
                             GolfChamfer.Params(n_scales=1, n_samples=1, n_variations=2), Context("g"))
    assert list(golf["hypotheses"]["key_names"]) == ["address", "top", "finish"]
