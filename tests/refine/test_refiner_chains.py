"""Candidate chains through init and refine (#15 item 2): the refiner screens the kept chain, its mirror
and the linker's rival on image evidence, refines the winner, stores the margin, and exports the
runner-up when the choice is ambiguous.

The synthetic case: a walking scene from a held-out trial; the *kept* chain is made of the frames half
a cycle away from the true key postures (the other leg in front), read as the key posture — the legs
are swapped all along, what the linker kept on the stress world's mirror scenes. Its mirror (the same
frames, every phase + ½) is the truth, and must win on the images.
"""
import numpy as np
import pytest

from keypose_flow.engine.stage import Context
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.chains import (ChainCandidate, ChainSettings, candidate_names, choose_chain,
                                        common_span, mirror_frame_heading, reduced_options)
from keypose_flow.refine.nelder_mead import NelderMeadOptions
from keypose_flow.refine.oracle import registration_from_groundtruth, track_artefact
from keypose_flow.refine.particle import ParticleOptions
from keypose_flow_plugins.appearance.part_histograms import PartHistograms
from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
from keypose_flow_plugins.evaluate.groundtruth import GroundTruthEvaluation
from keypose_flow_plugins.export.bvh import BvhExportStage
from keypose_flow_plugins.export.contact_sheet import ContactSheetExport
from keypose_flow_plugins.export.trajectory import TrajectoryExport
from keypose_flow_plugins.export.table import TableExport
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer
from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner

#: a small budget keeps the test short (the screening spends a quarter of it per window)
MAXFEV = 80


def _wrong_chain(scene, model, rng):
    """Track artefact of the frames half a cycle after the true key postures, taken for the key posture
    (noisy positions, true headings): the legs are swapped everywhere."""
    gt = scene["groundtruth"]
    kf = np.asarray(gt["key_frames"], int)
    half = int(round(np.median(np.diff(kf)) / 2))
    T = len(scene["frames"])
    f = kf + half
    f = f[(f >= 2) & (f <= T - 3)]
    xy = np.asarray(gt["root_pos"], float)[f, :2] + rng.normal(0, 0.03, (len(f), 2))
    head = np.asarray(gt["heading"], float)[f]
    alpha = np.repeat(model.train_coeffs.mean(0, keepdims=True), len(f), axis=0)
    return track_artefact(f, xy, head, alpha, np.zeros(len(f), int), frame_heading=head), kf


@pytest.fixture(scope="module")
def mirrored(walking_scene):
    model = load_shipped("walking")
    mm = model.to_artefact()
    reg = registration_from_groundtruth(walking_scene["groundtruth"], static=False)
    track, kf = _wrong_chain(walking_scene, model, np.random.default_rng(0))
    init = InterpolateInitializer().run({"track": track, "motion_model": mm, "registration": reg},
                                        InterpolateInitializer.Params(root_path="natural"),
                                        Context("init"))["poses"]
    bg = HomographyMosaicBackground().run({"scene": walking_scene, "registration": reg},
                                          HomographyMosaicBackground.Params(), Context("b"))["background"]
    app = PartHistograms().run({"scene": walking_scene, "registration": reg, "poses": init, "track": track},
                               PartHistograms.Params(), Context("a"))["appearance"]
    inputs = dict(scene=walking_scene, registration=reg, track=track, motion_model=mm, poses=init,
                  background=bg, appearance=app)
    return inputs, kf


def _refine(inputs, **kw):
    ctx = Context("refine")
    p = NelderMeadRefiner.Params(maxfev=MAXFEV, **kw)
    return NelderMeadRefiner().run(inputs, p, ctx)["poses"], ctx


def _phase_error(poses, kf, key_phase):
    """Median |phase − key phase| (cycles, wrapped to [0, 0.5]) of the poses at the true key frames."""
    d = np.mod(np.asarray(poses["phase"])[kf] - key_phase + 0.5, 1.0) - 0.5
    return float(np.median(np.abs(d)))


@pytest.mark.slow  # the scene and its refinements: 10-20 s
def test_initializer_writes_the_mirror_candidate(mirrored):
    inputs, _ = mirrored
    poses = inputs["poses"]
    assert set(poses["candidates"]) == {"mirror"}          # the oracle track has no rival chain
    m = poses["candidates"]["mirror"]
    f = np.asarray(inputs["track"]["frame"])
    np.testing.assert_array_equal(m["chain_frame"], np.sort(f))
    kp = load_shipped("walking").key_phases[0]
    # the same frames, the other leg in front: half a cycle from the kept chain's phase there
    d = np.mod(np.asarray(m["phase"])[f] - np.asarray(poses["phase"])[f], 1.0)
    np.testing.assert_allclose(d, 0.5, atol=1e-6)
    np.testing.assert_allclose(m["chain_key_phase"], np.mod(kp + 0.5, 1.0))


@pytest.mark.slow  # the scene and its refinements: 10-20 s
def test_mirror_candidate_with_better_evidence_wins(mirrored, walking_scene, monkeypatch):
    inputs, kf = mirrored
    kp = float(load_shipped("walking").key_phases[0])
    kf = kf[(kf >= 0) & (kf < len(walking_scene["frames"]))]
    before = _phase_error(inputs["poses"], kf, kp)
    assert before > 0.35                                   # the kept chain has the legs swapped
    poses, ctx = _refine(inputs, ambiguity_margin=0.0, leg_switch_margin=0.0, cue_agreement=False)
    assert str(poses["chain"]) == "mirror"
    names = [str(n) for n in np.asarray(poses["chain_names"]).astype(str)]
    ev = dict(zip(names, np.asarray(poses["chain_evidence"], float)))
    assert ev["mirror"] < ev["kept"]
    # the runner-up is the kept chain, half a cycle from the winner: the other leg in front
    assert dict(zip(names, np.asarray(poses["chain_phase_offset"], float)))["kept"] > 0.35
    # the margin is stored: with the paired leg evidence (the default) it is the paired statistic, the
    # mirror's legs better than the kept chain's as the screened evidence also says (0.28 vs 0.21 here)
    assert poses["chain_margin"] > 0 and poses["chain_margin"] != pytest.approx(ev["kept"] - ev["mirror"])
    # the refined motion follows the mirror: the legs are right at the true key postures
    assert _phase_error(poses, kf, kp) < 0.15
    codes = [d.code for d in ctx.diagnostics]
    assert "chains" in codes and "left_right_ambiguous" not in codes
    assert "runner_up" not in poses and poses["chain_ambiguous"] is False
    # the chain's key postures (what the contact sheet, trajectory and evaluation show) are the true key
    # postures, half a cycle from the kept detections the linker's track still holds
    keys = np.asarray(poses["chain_keys"]["frame"])
    assert len(keys) >= 2
    assert np.all(np.min(np.abs(keys[:, None] - kf[None, :]), axis=1) <= 2)
    track = inputs["track"]
    assert np.all(np.min(np.abs(np.asarray(track["frame"])[:, None] - kf[None, :]), axis=1) > 5)
    ev = GroundTruthEvaluation().run({"scene": walking_scene, "poses": poses, "track": track},
                                     GroundTruthEvaluation.Params(), Context("e"))["evaluation"]["metrics"]
    assert ev["track_precision"] == 1.0 and ev["track_n"] == len(keys)     # the linker's frames: 0
    sheet = ContactSheetExport().run({"scene": walking_scene, "poses": poses, "track": track,
                                      "registration": inputs["registration"]},
                                     ContactSheetExport.Params(frames="track"), Context("c"))["image"]
    np.testing.assert_array_equal(sheet["frames"], keys)
    import keypose_flow_plugins.export.trajectory as trajectory_module
    drawn = {}
    monkeypatch.setattr(trajectory_module, "trajectory_figure",
                        lambda *a, detections_xy=None, **kw: drawn.setdefault("xy", detections_xy) is None or b"png")
    TrajectoryExport().run({"scene": walking_scene, "poses": poses, "track": track}, TrajectoryExport.Params(),
                           Context("t"))
    np.testing.assert_allclose(drawn["xy"], poses["chain_keys"]["ground_xy"])
    # without candidate chains the refiner keeps the wrong chain (what it did before)
    only, ctx2 = _refine(inputs, chains=False)
    assert "chain" not in only and _phase_error(only, kf, kp) > 0.35
    assert "chains" not in [d.code for d in ctx2.diagnostics]


@pytest.mark.slow  # the scene and its refinements: 10-20 s
def test_small_margin_warns_and_carries_the_runner_up(mirrored, tmp_path):
    inputs, _ = mirrored
    poses, ctx = _refine(inputs, ambiguity_margin=1e6, leg_switch_margin=0.0)      # every margin is "small"
    codes = [d.code for d in ctx.diagnostics]
    assert "left_right_ambiguous" in codes
    assert str(poses["runner_up_chain"]) == "kept" and str(poses["chain"]) == "mirror"
    ru = poses["runner_up"]
    assert ru["markers"].shape == poses["markers"].shape
    assert not np.allclose(ru["phase"], poses["phase"])
    # the exports write the runner-up beside the main files
    scene, mm = inputs["scene"], inputs["motion_model"]
    folder = {"path": str(tmp_path)}
    b = BvhExportStage().run({"poses": poses, "scene": scene, "motion_model": mm, "folder": folder},
                             BvhExportStage.Params(), Context("bvh"))
    t = TableExport().run({"poses": poses, "scene": scene, "folder": folder}, TableExport.Params(), Context("t"))
    assert (tmp_path / "poses.bvh").is_file() and (tmp_path / "poses_runner_up.bvh").is_file()
    assert (tmp_path / "poses.csv").is_file() and (tmp_path / "poses_runner_up.csv").is_file()
    assert b["runner_up"]["n_bytes"] > 0 and t["runner_up"]["n_bytes"] > 0
    assert (tmp_path / "poses_runner_up.bvh").read_bytes() != (tmp_path / "poses.bvh").read_bytes()
    header = (tmp_path / "poses_runner_up.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(tmp_path / "poses_runner_up.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, header.index("phase")], ru["phase"], atol=1e-5)
    # a later run that is not ambiguous leaves no runner-up file behind
    clear = {k: v for k, v in poses.items() if k not in ("runner_up", "runner_up_chain")}
    b2 = BvhExportStage().run({"poses": clear, "scene": scene, "motion_model": mm, "folder": folder},
                              BvhExportStage.Params(), Context("bvh"))
    t2 = TableExport().run({"poses": clear, "scene": scene, "folder": folder}, TableExport.Params(), Context("t"))
    assert not (tmp_path / "poses_runner_up.bvh").exists() and not (tmp_path / "poses_runner_up.csv").exists()
    assert (tmp_path / "poses.bvh").is_file() and b2["runner_up"]["n_bytes"] == 0 == t2["runner_up"]["n_bytes"]


@pytest.mark.slow  # the scene and its refinements: 10-20 s
def test_kept_chain_stays_without_a_clear_margin_and_warns(mirrored):
    inputs, _ = mirrored
    poses, ctx = _refine(inputs, ambiguity_margin=0.15, leg_switch_margin=1e6)   # no margin is clear enough
    assert str(poses["chain"]) == "kept" and str(poses["runner_up_chain"]) == "mirror"
    assert poses["chain_margin"] < 0                          # the runner-up has the better evidence
    assert "left_right_ambiguous" in [d.code for d in ctx.diagnostics]


# ------------------------------------------------------------------ the pieces, without a scene
def test_candidate_names_and_options():
    assert candidate_names(["shifted", "mirror", "mirror"]) == ["kept", "shifted", "mirror"]
    with pytest.raises(ValueError, match="unknown candidate 'flipped'"):
        candidate_names(["flipped"])
    assert reduced_options(NelderMeadOptions(maxfev=300), 0.25).maxfev == 75
    assert reduced_options(ParticleOptions(n_layers=10), 0.25).n_layers == 2
    with pytest.raises(ValueError):
        reduced_options(NelderMeadOptions(), 0.0)


def test_mirror_heading_turns_the_hip_twist_around():
    fh = np.array([0.0, 1.0, 3.1])
    hip = fh + np.array([0.1, -0.05, 0.08])
    m = mirror_frame_heading(fh, hip)
    np.testing.assert_allclose(hip - m, -(hip - fh))        # the same hip line, the twist the other way


def _cand(name, frames):
    T = 100
    init = type("I", (), {})()
    return ChainCandidate(name, np.asarray(frames), np.zeros(len(frames)), init)


def test_common_span_drops_a_candidate_that_shares_too_few_frames():
    span, use = common_span([_cand("kept", [10, 40, 70]), _cand("mirror", [10, 40, 70]),
                             _cand("shifted", [25, 55, 85])], 10)
    assert span == (25, 70) and use == [True, True, True]
    span, use = common_span([_cand("kept", [10, 40]), _cand("shifted", [35, 90])], 10)
    assert span == (10, 40) and use == [True, False]


def test_choose_chain_needs_the_kept_chain_first():
    with pytest.raises(ValueError, match="kept chain"):
        choose_chain(None, [_cand("mirror", [1, 2])], None, NelderMeadOptions(), ChainSettings())


# ------------------------------------------------------------------ the decision, on given evidence
def _decide(monkeypatch, evidence, phases=None, n=20, **settings):
    """choose_chain on candidates whose screened evidence is given per frame: {name: (likelihood, edge)}
    (arrays of n frames or scalars); phases {name: phase offset of its motion, cycles}. The rule decided on
    the screened evidence as it is (``leg_evidence: screened``, ``leg_switch_margin`` 0.1: the defaults
    until 2026-12-18f; the paired rule, today's default, is tested in test_chains_paired.py)."""
    import keypose_flow.refine.chains as chains
    import keypose_flow.refine.windows as windows

    settings = {"leg_evidence": "screened", "leg_switch_margin": 0.1, **settings}

    T = n + 20
    phases = phases or {}
    names = list(evidence)
    screened = []

    class Screened:
        def __init__(self, name):
            self.name = name
            self.phase = np.arange(T) / 30.0 + phases.get(name, 0.5 if "mirror" in name else 0.0)
            self.alpha = np.zeros((T, 1))
            self.root_xy = np.zeros((T, 2))
            self.heading = np.zeros(T)
            self.n_evals = 10

    def fake_refine(data, init, wins, settings, opts, **kw):
        screened.append(data)
        return Screened(data)

    def fake_evidence(data, phase, alpha, root_xy, heading, span, settings, body_pixels=None, stride=1,
                      parts=False):
        lk, ed = (np.broadcast_to(np.asarray(v, float), (n,)).copy() for v in evidence[data])
        return lk + ed, 1000.0, lk, ed

    monkeypatch.setattr(windows, "refine_track", fake_refine)
    monkeypatch.setattr(chains, "sequence_evidence", fake_evidence)
    cands = [ChainCandidate(nm, np.array([10, 10 + n - 1]), np.zeros(2), None) for nm in names]
    choice = choose_chain(lambda c: c.name, cands, None, NelderMeadOptions(), ChainSettings(**settings))
    return choice, screened


def test_the_rivals_win_does_not_decide_the_legs(monkeypatch):
    # stress w05 / w26 / w47: the rival chain (other frames, other positions) explains the images much better
    # than the kept detections, with its legs at chance; the legs are then decided between the rival and its
    # own mirror, which is screened only now
    rng = np.random.default_rng(0)
    ev = {"kept": (-1.0, 0.6), "mirror": (-0.9, 0.62), "shifted": (-2.0 + 0.05 * rng.normal(size=20), 0.5),
          "shifted_mirror": (-2.4 + 0.05 * rng.normal(size=20), 0.45)}
    choice, screened = _decide(monkeypatch, ev)
    assert choice.winner_name == "shifted_mirror" and choice.runner_up_name == "shifted"
    assert choice.margin == pytest.approx(0.45, abs=0.05) and choice.rival_won
    # the images moved the walker to the rival's detections: on the margin alone the choice does not warn
    # (rival_warns, off by default, makes every such win warn)
    assert not choice.ambiguous(0.15) and _decide(monkeypatch, ev, rival_warns=True)[0].ambiguous(0.15)
    # the rival's mirror is not screened when the rival loses
    ev["shifted"] = (-0.5, 0.6)
    choice, screened = _decide(monkeypatch, ev)
    assert choice.winner_name == "kept" and choice.runner_up_name == "mirror" and "shifted_mirror" not in screened
    assert np.isnan(choice.evidence[3])


def test_leg_order_is_decided_on_the_same_detections(monkeypatch):
    # stress w45 / w47 (train): the mirror of the kept detections is better by 0.14: it replaces the kept
    # chain (leg_switch_margin 0.1), though the rival is better still by less than switch_margin
    ev = {"kept": (-1.0, 0.5), "mirror": (-1.14, 0.5), "shifted": (-1.2, 0.5)}
    choice, _ = _decide(monkeypatch, ev)
    assert choice.winner_name == "mirror" and choice.runner_up_name == "kept"
    assert choice.margin == pytest.approx(0.14)
    # below the leg switch the kept chain stays, and the better runner-up warns (negative margin)
    ev["mirror"] = (-1.05, 0.5)
    choice, _ = _decide(monkeypatch, ev)
    assert choice.winner_name == "kept" and choice.margin == pytest.approx(-0.05) and choice.ambiguous(0.15)


def test_disagreeing_cues_warn(monkeypatch):
    # stress w30 (test): the likelihood prefers the kept chain by 0.22 nats per frame, the edge term the
    # mirror by 0.02: a margin of 0.2 above the 0.15 threshold, but the cues contradict each other
    rng = np.random.default_rng(1)
    noise = 0.1 * rng.normal(size=20)
    ev = {"kept": (-1.22 + noise, 0.50), "mirror": (-1.0 + noise, 0.48)}
    choice, _ = _decide(monkeypatch, ev)
    assert choice.winner_name == "kept" and choice.margin == pytest.approx(0.2) and choice.cues_disagree
    assert choice.ambiguous(0.15)
    assert not _decide(monkeypatch, ev, cue_agreement=False)[0].ambiguous(0.15)
    ev["mirror"] = (-1.0 + noise, 0.52)                  # both cues prefer the kept chain
    choice, _ = _decide(monkeypatch, ev)
    assert not choice.cues_disagree and not choice.ambiguous(0.15)


def test_a_margin_within_the_noise_of_few_frames_warns(monkeypatch):
    # stress w05 (test): 9-10 frames scored, per-frame differences of ~1 nat: a mean margin of 0.17 is 0.5
    # standard errors
    rng = np.random.default_rng(2)
    d0 = rng.normal(size=10)
    d0 = (d0 - d0.mean()) / d0.std(ddof=1)
    d = d0 + 0.17
    ev = {"kept": (-1.0 - d, 0.5), "mirror": (-1.0, 0.5)}
    choice, _ = _decide(monkeypatch, ev, n=10, leg_switch_margin=1.0)
    assert choice.winner_name == "kept" and choice.margin == pytest.approx(0.17)
    assert choice.margin_z == pytest.approx(0.17 * np.sqrt(10), abs=1e-6) and choice.ambiguous(0.15)
    ev = {"kept": (-1.0 - 0.1 * d0 - 0.17, 0.5), "mirror": (-1.0, 0.5)}   # the same margin, ten times less noise
    choice, _ = _decide(monkeypatch, ev, n=10, leg_switch_margin=1.0)
    assert choice.margin_z > 2 and not choice.ambiguous(0.15)


def test_a_quarter_cycle_phase_of_the_kept_detections_wins_on_clear_evidence(monkeypatch):
    # stress w35 / w18: the detector's key phase a quarter cycle off (seen from behind, the legs-apart and
    # the legs-passing postures look alike): neither the kept chain nor its mirror has the legs right
    phases = {"quarter": 0.25, "three_quarter": 0.75}
    ev = {"kept": (-1.0, 0.5), "mirror": (-0.8, 0.5), "quarter": (-1.02, 0.5), "three_quarter": (-1.3, 0.5)}
    choice, _ = _decide(monkeypatch, ev, phases=phases)
    assert choice.winner_name == "three_quarter" and choice.runner_up_name == "quarter"
    assert choice.margin == pytest.approx(0.28) and choice.phase_margin == pytest.approx(0.30)
    assert not choice.ambiguous(0.15)
    # a quarter phase better by less than phase_switch_margin: the kept chain stays (the linker's phase is
    # the prior), the quarter's advantage is recorded; the warning is the mirror's margin's
    ev["three_quarter"] = (-1.06, 0.5)
    choice, _ = _decide(monkeypatch, ev, phases=phases)
    assert choice.winner_name == "kept" and choice.runner_up_name == "mirror"
    assert choice.phase_margin == pytest.approx(-0.06) and choice.margin == pytest.approx(0.2)
    assert not choice.ambiguous(0.15)
    # a lower phase_switch_margin lets it win
    choice, _ = _decide(monkeypatch, ev, phases=phases, phase_switch_margin=0.05)
    assert choice.winner_name == "three_quarter"
    # off: the quarter phases are never screened, the mirror decides alone
    ev["three_quarter"] = (-1.3, 0.5)
    choice, screened = _decide(monkeypatch, {k: ev[k] for k in ("kept", "mirror")})
    assert choice.winner_name == "kept" and "three_quarter" not in screened


def test_phase_shifted_candidate_keeps_the_detections_and_turns_the_frame_heading():
    from keypose_flow.refine.chains import hip_twist, phase_shifted
    from keypose_flow.refine.initialize import InitialMotion

    model = load_shipped("walking")
    T = 60
    frames = np.array([5, 35])
    alpha = np.repeat(model.train_coeffs.mean(0, keepdims=True), T, axis=0)
    init = InitialMotion(phase=(np.arange(T) - 5) / 30.0, alpha=alpha, root_xy=np.c_[np.arange(T) * 0.04, np.zeros(T)],
                         heading=np.full(T, 0.3), valid=np.ones(T, bool), window=np.zeros(T, int))
    kept = ChainCandidate("kept", frames, np.zeros(2), init, ground_xy=np.zeros((2, 2)), heading=np.full(2, 0.3),
                          key=np.zeros(2, int))
    q = phase_shifted(kept, model, 0.25, "quarter")
    assert q.name == "quarter" and np.array_equal(q.frames, frames) and np.allclose(q.key_phases, 0.25)
    np.testing.assert_allclose(q.init.phase, init.phase + 0.25)
    np.testing.assert_array_equal(q.init.root_xy, init.root_xy)
    assert q.joints.shape[0] == T and np.isfinite(q.joints).all()
    # the same hip line: frame heading + the twist at the new phase = the kept frame heading + its twist
    o0 = hip_twist(model, init.phase[frames], alpha[frames])
    o1 = hip_twist(model, q.init.phase[frames], alpha[frames])
    np.testing.assert_allclose(np.angle(np.exp(1j * (q.init.heading[frames] + o1 - (init.heading[frames] + o0)))),
                               0.0, atol=0.02)
    # the quarter's own twist is not the kept chain's (the correction does something)
    assert np.abs(np.angle(np.exp(1j * (o1 - o0)))).max() > 0.01


def test_the_chain_choice_weighs_the_edge_term_by_its_own_setting(monkeypatch):
    # the chain choice scores candidates with evidence_edge_weight (8: on the stress world's train-trial
    # scenes the edge term, which sees which limb occludes which, told a chain from its mirror where the
    # pixel likelihood did not); without the setting, image_evidence's default weight
    import keypose_flow.refine.evidence as evidence
    from keypose_flow.refine.chains import sequence_evidence
    from keypose_flow.refine.windows import RefineSettings

    seen = []

    def fake_image_evidence(joints, frames, cameras, body, hist, space, background_hist=None, backgrounds=None,
                            valid=None, settings=None, body_scale=1.0, rest_joints=None, body_pixels=None):
        seen.append(float(settings.edge_weight))
        n = len(joints)
        z = np.zeros(n)
        return evidence.ImageEvidence(per_frame=z, likelihood=z, edge=z, edge_cost=z, total=0.0, body_pixels=1.0,
                                      n_valid=n)

    monkeypatch.setattr(evidence, "image_evidence", fake_image_evidence)
    model = load_shipped("walking")
    T = 12
    data = type("D", (), dict(model=model, frames=np.zeros((T, 4, 4, 3), np.uint8), cameras=[None] * T, body=None,
                              hist=None, space="rgb", background_hist=None, backgrounds=None, body_scale=1.0))()
    motion = (np.linspace(0, 0.4, T), np.zeros((T, model.n_components)), np.zeros((T, 2)), np.zeros(T))
    params = NelderMeadRefiner.Params()
    assert params.evidence_edge_weight == 8.0 and params.edge_weight == 0.0    # the refiners' own term stays off
    sequence_evidence(data, *motion, (2, 9), params)
    sequence_evidence(data, *motion, (2, 9), NelderMeadRefiner.Params(evidence_edge_weight=3.0))
    sequence_evidence(data, *motion, (2, 9), RefineSettings())
    assert seen == [8.0, 3.0, evidence.EvidenceSettings().edge_weight]
