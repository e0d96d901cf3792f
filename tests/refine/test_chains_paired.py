"""The paired leg evidence of the chain choice (``leg_evidence: paired``): each screened motion scored again
with the other leg in front, so that where each screening put the body cancels out of the leg decision."""
import numpy as np
import pytest

from keypose_flow.refine.chains import ChainCandidate, ChainSettings, choose_chain, swapped_legs
from keypose_flow.refine.nelder_mead import NelderMeadOptions


def _decide(monkeypatch, placed, legs, fit, n=20, **settings):
    """choose_chain on ``kept`` and ``mirror`` whose evidence per frame is: the screening's placement
    ``placed[name]`` (nats, lower is better), minus ``legs`` when the motion has the mirror's leg order
    (phase + ½ of the kept one's), minus ``fit`` when the motion is the one its screening fitted (not swapped)."""
    import keypose_flow.refine.chains as chains
    import keypose_flow.refine.windows as windows

    T = n + 20
    offset = {"kept": 0.0, "mirror": 0.5}

    class Screened:
        def __init__(self, name):
            self.phase = np.arange(T) / 30.0 + offset[name]
            self.alpha = np.zeros((T, 1))
            self.root_xy = np.zeros((T, 2))
            self.heading = np.zeros(T)
            self.n_evals = 10

    def fake_refine(data, init, wins, settings, opts, **kw):
        return Screened(data)

    def fake_evidence(data, phase, alpha, root_xy, heading, span, settings, body_pixels=None, stride=1,
                      parts=False):
        own = Screened(data).phase
        swapped = not np.allclose(phase, own)
        d = np.mod(phase[0] - Screened("kept").phase[0], 1.0)
        mirror_order = abs(d - 0.5) < 0.25
        lk = np.full(n, placed[data] - (legs if mirror_order else 0.0) - (0.0 if swapped else fit))
        ed = np.zeros(n)
        return lk + ed, 1000.0, lk, ed

    monkeypatch.setattr(windows, "refine_track", fake_refine)
    monkeypatch.setattr(chains, "sequence_evidence", fake_evidence)
    cands = [ChainCandidate(nm, np.array([10, 10 + n - 1]), np.zeros(2), None) for nm in ("kept", "mirror")]
    return choose_chain(lambda c: c.name, cands, None, NelderMeadOptions(), ChainSettings(**settings))


def test_the_paired_evidence_tells_the_legs_where_the_screenings_placed_the_body_differently(monkeypatch):
    # the kept chain's screening placed the body better by 0.2 nats per frame, the images prefer the mirror's
    # legs by 0.15: compared as screened the kept chain stays (better by 0.05), the paired evidence switches
    placed, legs, fit = {"kept": 0.0, "mirror": 0.2}, 0.15, 0.3
    screened = _decide(monkeypatch, placed, legs, fit, leg_switch_margin=0.07, phase_candidates=False,
                       leg_evidence="screened")
    assert screened.winner_name == "kept" and screened.margin == pytest.approx(0.05)
    paired = _decide(monkeypatch, placed, legs, fit, leg_switch_margin=0.07, phase_candidates=False,
                     leg_evidence="paired")
    assert paired.winner_name == "mirror"
    assert paired.margin == pytest.approx(legs)          # the placement and the self-fit cancel
    assert not paired.ambiguous(0.1) and paired.ambiguous(0.2)


def test_the_paired_margin_keeps_the_kept_chain_below_leg_switch_margin(monkeypatch):
    placed, legs, fit = {"kept": 0.0, "mirror": -0.5}, 0.05, 0.3   # the mirror placed much better
    choice = _decide(monkeypatch, placed, legs, fit, leg_switch_margin=0.07, phase_candidates=False,
                     leg_evidence="paired")
    assert choice.winner_name == "kept" and choice.margin == pytest.approx(-0.05)
    assert choice.ambiguous(0.1)                          # the winner stayed against better leg evidence


def test_by_default_the_paired_evidence_decides_the_legs_without_a_prior_and_warns_below_0_1(monkeypatch):
    # stress w30 (test, 2026-12-18f): the linker kept the wrong legs; the mirror's legs explain the images better
    # by 0.046 nats per frame (paired), which the former prior (leg_switch_margin 0.1, screened) did not let win
    defaults = ChainSettings()
    assert (defaults.leg_evidence, defaults.leg_switch_margin, defaults.ambiguity_margin) == ("paired", 0.0, 0.1)
    placed, legs, fit = {"kept": 0.0, "mirror": 0.1}, 0.046, 0.3
    choice = _decide(monkeypatch, placed, legs, fit, phase_candidates=False)
    assert choice.winner_name == "mirror" and choice.margin == pytest.approx(legs)
    assert choice.ambiguous(defaults.ambiguity_margin)          # a small margin still warns
    choice = _decide(monkeypatch, placed, 0.16, fit, phase_candidates=False)
    assert choice.winner_name == "mirror" and not choice.ambiguous(defaults.ambiguity_margin)
    # no leg evidence either way: the linker's chain stays (a tie goes to the kept chain), and warns
    choice = _decide(monkeypatch, placed, 0.0, fit, phase_candidates=False)
    assert choice.winner_name == "kept" and choice.ambiguous(defaults.ambiguity_margin)


def test_swapped_legs_without_a_model_moves_the_phase_only():
    phase, heading = swapped_legs(None, np.array([0.1, 0.7]), np.zeros((2, 3)), np.array([0.2, 0.3]))
    np.testing.assert_allclose(phase, [0.6, 1.2])
    np.testing.assert_allclose(heading, [0.2, 0.3])


def test_swapped_legs_keeps_the_hip_line():
    from keypose_flow.evaluation import heading_from_markers
    from keypose_flow.mocap import MARKER_NAMES
    from keypose_flow.motion_model import load_shipped

    model = load_shipped("walking")
    ph = np.linspace(0.0, 0.9, 10)
    al = np.zeros((10, model.n_components))
    hd = np.full(10, 0.4)
    sp, sh = swapped_legs(model, ph, al, hd)
    a = heading_from_markers(np.asarray(model.markers(ph, al, np.zeros((10, 2)), hd), float), list(MARKER_NAMES))
    b = heading_from_markers(np.asarray(model.markers(sp, al, np.zeros((10, 2)), sh), float), list(MARKER_NAMES))
    np.testing.assert_allclose(np.angle(np.exp(1j * (a - b))), 0.0, atol=1e-6)
