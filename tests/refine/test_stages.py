"""The refine stages end to end on synthetic scenes from the held-out `test` trials, with tracks made
from the true key-posture frames (noisy positions and headings), using the shipped motion models."""
import numpy as np
import pytest

from keypose_flow.artefacts.poses import Poses, PoseSequence
from keypose_flow.engine.stage import Context
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.oracle import registration_from_groundtruth, track_artefact, track_from_groundtruth
from keypose_flow_plugins.appearance.part_histograms import PartHistograms
from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
from keypose_flow_plugins.background.static_median import StaticMedianBackground
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer
from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner
from keypose_flow_plugins.refiner.particle import ParticleRefiner

POSE_FIELDS = {"phase", "alpha", "root_pos", "heading", "rotations", "joints", "markers", "valid", "body_scale",
               "frame_kind"}
#: walking: the candidate chains of the initialiser and the refiner's choice between them (docs/link.md)
CHAIN_FIELDS = set(Poses.field_specs()) - set(PoseSequence.field_specs())


def prepare(scene, activity, seed=0, keep=None):
    model = load_shipped(activity)
    gt = scene["groundtruth"]
    static = activity == "golf"
    reg = registration_from_groundtruth(gt, static=static)
    track = track_from_groundtruth(gt, model.key_names, model.train_coeffs, rng=seed,
                                   position_noise=0.1, heading_noise=0.3, alpha_noise=0.5,
                                   eigenvalues=model.eigenvalues, periodic=model.periodic)
    if keep is not None:
        track = track_artefact(*(np.asarray(track[k])[keep] for k in ("frame", "ground_xy", "heading", "alpha",
                                                                      "key")))
    mm = model.to_artefact()
    # headings perturbed by 0.3 rad (17°, four times the detected tracks' mean error): the natural spline,
    # which does not use them; the default Hermite path steers along them (initial / refined error 96 / 96
    # mm against 84 / 58 mm with the natural spline; docs/refine.md)
    init = InterpolateInitializer().run({"track": track, "motion_model": mm, "registration": reg},
                                        InterpolateInitializer.Params(root_path="natural"),
                                        Context("init"))["poses"]
    if static:
        bg = StaticMedianBackground().run({"scene": scene}, StaticMedianBackground.Params(), Context("b"))
    else:
        bg = HomographyMosaicBackground().run({"scene": scene, "registration": reg},
                                              HomographyMosaicBackground.Params(), Context("b"))
    app = PartHistograms().run({"scene": scene, "registration": reg, "poses": init, "track": track},
                               PartHistograms.Params(), Context("a"))["appearance"]
    return dict(scene=scene, registration=reg, track=track, motion_model=mm, poses=init,
                background=bg["background"], appearance=app)


def marker_error(poses, scene):
    v = np.asarray(poses["valid"], bool)
    return float(np.linalg.norm(poses["markers"][v] - scene["groundtruth"]["markers"][v], axis=-1).mean())


@pytest.fixture(scope="module")
def walking_inputs(walking_scene):
    gt = walking_scene["groundtruth"]
    return prepare(walking_scene, "walking")          # 70 frames: three key postures, two cycles


@pytest.fixture(scope="module")
def golf_inputs(golf_scene):
    return prepare(golf_scene, "golf")


def test_initializer_contract(walking_inputs, walking_scene):
    p = walking_inputs["poses"]
    T = len(walking_scene["frames"])
    assert set(p) - CHAIN_FIELDS == POSE_FIELDS and "mirror" in p["candidates"]
    assert p["markers"].shape == (T, 15, 3) and p["joints"].shape[0] == T
    # one cycle (31 frames) is extrapolated past the first and last detection (3, 65): all 70 frames
    f = np.asarray(walking_inputs["track"]["frame"])
    assert p["valid"].sum() == min(f.max() + 31, T - 1) - max(f.min() - 31, 0) + 1
    # the root follows the detections
    f = walking_inputs["track"]["frame"]
    np.testing.assert_allclose(p["root_pos"][f, :2], walking_inputs["track"]["ground_xy"], atol=0.06)


def test_appearance_contract(walking_inputs):
    a = walking_inputs["appearance"]
    assert a["hist"].shape == (13, 8, 8, 8) and a["background_hist"].shape == (8, 8, 8)
    np.testing.assert_allclose(a["hist"].reshape(13, -1).sum(1), 1.0)
    assert a["hist"].min() > 0 and a["space"] == "hsv" and a["bins"] == 8


def test_particle_refiner_runs_and_is_seeded(walking_inputs):
    inp = dict(walking_inputs)
    tr = track_artefact(*(np.asarray(inp["track"][k])[:2] for k in ("frame", "ground_xy", "heading", "alpha",
                                                                      "key")))     # one window
    inp["track"] = tr
    poses = dict(inp["poses"])                               # ... and no extrapolated end windows
    t = np.arange(len(poses["valid"]))
    poses["valid"] = (t >= tr["frame"][0]) & (t <= tr["frame"][1])
    inp["poses"] = poses
    P = ParticleRefiner.Params(n_particles=12, n_layers=3, seed=5, chains=False)   # one chain: the budget is known
    a = ParticleRefiner().run(inp, P, Context("r"))["poses"]
    b = ParticleRefiner().run(inp, P, Context("r"))["poses"]
    assert a["n_evals"] == 36 and a["trace"].min() <= a["trace"][0]
    np.testing.assert_array_equal(a["markers"], b["markers"])


@pytest.mark.slow  # ~5 s each
def test_walking_refinement_lowers_marker_error(walking_inputs, walking_scene):
    out = NelderMeadRefiner().run(walking_inputs, NelderMeadRefiner.Params(maxfev=250), Context("r"))["poses"]
    assert set(out) - CHAIN_FIELDS == POSE_FIELDS | {"trace", "n_evals", "image_support"}
    assert out["n_evals"] == len(out["trace"]) > 0
    e0, e1 = marker_error(walking_inputs["poses"], walking_scene), marker_error(out, walking_scene)
    assert e1 < 0.9 * e0, (e0, e1)        # 82 -> 70 mm (foot term on, joins averaged)


@pytest.mark.slow  # ~5 s each
def test_golf_refinement_lowers_marker_error(golf_inputs, golf_scene):
    # the paper's objective (no foot term) lowers the error (70.1 -> 65.1 mm); the foot term (the model's
    # own stance labels, planted points do not drift) costs at most 5 % of that (63.3 mm; the earlier
    # term with every point planted throughout: 78.0 mm)
    out = NelderMeadRefiner().run(golf_inputs, NelderMeadRefiner.Params(maxfev=250, foot_contact=False),
                                  Context("r"))["poses"]
    e0, e1 = marker_error(golf_inputs["poses"], golf_scene), marker_error(out, golf_scene)
    assert e1 < e0, (e0, e1)
    feet = NelderMeadRefiner().run(golf_inputs, NelderMeadRefiner.Params(maxfev=250), Context("r"))["poses"]
    assert marker_error(feet, golf_scene) < 1.05 * e1, (e1, marker_error(feet, golf_scene))
    # golf: the model's ground reference point never moves during the swing (the root itself shifts
    # with the golfer's weight, as the motion model says)
    from keypose_flow.motion_model import MotionModel
    from keypose_flow.refine.poses import reference_root_xy
    model = MotionModel.from_artefact(golf_inputs["motion_model"])
    v = out["valid"]
    xy = reference_root_xy(model, out["phase"], out["alpha"], out["root_pos"], out["heading"])[v]
    assert np.ptp(xy, axis=0).max() < 1e-6


def test_reference_root_roundtrip(golf_inputs):
    from keypose_flow.motion_model import MotionModel
    from keypose_flow.refine.poses import poses_artefact, reference_root_xy
    model = MotionModel.from_artefact(golf_inputs["motion_model"])
    p = golf_inputs["poses"]
    xy = reference_root_xy(model, p["phase"], p["alpha"], p["root_pos"], p["heading"])
    again = poses_artefact(model, p["phase"], p["alpha"], xy, p["heading"], p["valid"])
    np.testing.assert_allclose(again["markers"], p["markers"], atol=1e-9)


def test_artefacts_survive_the_hdf5_store(golf_inputs, golf_scene, tmp_path):
    """Every refine artefact goes through the engine's store and back into the next stage."""
    from keypose_flow.engine.h5store import read_artefact, write_artefact
    from keypose_flow_plugins.background.none import NoBackground

    def roundtrip(name, art):
        p = str(tmp_path / f"{name}.h5")
        write_artefact(p, art, {"plugin": name})
        return read_artefact(p)

    none = NoBackground().run({"scene": golf_scene}, NoBackground.Params(), Context("n"))["background"]
    inputs = dict(golf_inputs)
    for k in ("poses", "appearance", "track", "registration", "motion_model"):
        inputs[k] = roundtrip(k, golf_inputs[k])
    inputs["background"] = roundtrip("none", none)
    assert inputs["background"]["enabled"] is False or inputs["background"]["enabled"] == False  # noqa: E712
    out = NelderMeadRefiner().run(inputs, NelderMeadRefiner.Params(maxfev=20), Context("r"))["poses"]
    back = roundtrip("refined", out)
    assert set(back) == POSE_FIELDS | {"trace", "n_evals", "image_support"} and back["n_evals"] == out["n_evals"]
    assert np.isnan(back["image_support"]).all()      # no background model: no support measured


def test_windows_join_continuously_and_foot_term_is_used(walking_inputs):
    """``continuity='average'`` gives one root state per join; the foot term changes the result."""
    from keypose_flow.motion_model import MotionModel
    from keypose_flow.refine.poses import reference_root_xy
    model = MotionModel.from_artefact(walking_inputs["motion_model"])
    joins = np.sort(walking_inputs["track"]["frame"])[1:-1]

    def run(**kw):
        ctx = Context("r")
        out = NelderMeadRefiner().run(walking_inputs, NelderMeadRefiner.Params(maxfev=40, **kw), ctx)["poses"]
        xy = reference_root_xy(model, out["phase"], out["alpha"], out["root_pos"], out["heading"])
        v = out["valid"]
        step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        med = np.median(step[v[1:] & v[:-1]])
        return out, step[joins - 1] / med, ctx

    on, jump_on, _ = run()
    off, jump_off, _ = run(foot_contact=False, continuity="none")
    assert jump_on.max() < 2.0, jump_on                    # a frame-to-frame step like any other
    assert not np.allclose(on["markers"], off["markers"])
    with pytest.raises(ValueError, match="continuity"):
        run(continuity="smooth")
