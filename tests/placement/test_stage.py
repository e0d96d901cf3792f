"""placement/ground_contact as a stage: on a synthetic walk (a person unlike the standard body, the initial
poses 25 cm too far) the poses come out at the person's size and near its depth, and the refiner runs on
them with the depth anchor."""
import numpy as np
import pytest

from keypose_flow.engine.stage import Context
from keypose_flow_plugins.placement.ground_contact import GroundContactPlacement
from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner
from keypose_flow.refine.poses import poses_artefact, reference_root_xy
from tests.refine.test_stages import prepare

pytestmark = pytest.mark.slow          # a rendered 70-frame scene: ~30 s


@pytest.fixture(scope="module")
def walking(cmu_dir):
    from keypose_flow.scenes.synth import SynthConfig, synthesize
    scene = synthesize(SynthConfig(activity="walking", camera="follow", n_frames=70, seed=3,
                                   body_scale=1.08, mocap_dir=str(cmu_dir))).artefact()
    return scene, prepare(scene, "walking")


def _depth_error(poses, scene):
    """Median |root error| along the camera's horizontal line of sight, metres."""
    gt = scene["groundtruth"]
    v = np.flatnonzero(np.asarray(poses["valid"], bool))
    C = -np.einsum("tji,tj->ti", gt["R"][v], gt["t"][v])[:, :2]
    rt = np.asarray(gt["root_pos"])[v, :2]
    e = (rt - C) / np.linalg.norm(rt - C, axis=1, keepdims=True)
    return float(np.median(np.abs(((np.asarray(poses["root_pos"])[v, :2] - rt) * e).sum(1))))


def _pushed_away(inputs, scene, d=0.25):
    """The initial poses moved ``d`` metres away from the camera (biased detections' ground points)."""
    from keypose_flow.motion_model import MotionModel
    p = inputs["poses"]
    model = MotionModel.from_artefact(inputs["motion_model"])
    head = np.unwrap(p["heading"])
    xy = reference_root_xy(model, p["phase"], p["alpha"], p["root_pos"], head)
    gt = scene["groundtruth"]
    C = -np.einsum("tji,tj->ti", gt["R"], gt["t"])[:, :2]
    e = (xy - C) / np.linalg.norm(xy - C, axis=1, keepdims=True)
    return poses_artefact(model, p["phase"], p["alpha"], xy + d * e, head, p["valid"])


def test_placement_stage_scales_and_places_and_the_refiner_holds_it(walking):
    scene, inputs = walking
    far = _pushed_away(inputs, scene)
    ins = {k: inputs[k] for k in ("scene", "registration", "motion_model", "background")}
    ins["poses"] = far
    out = GroundContactPlacement().run(ins, GroundContactPlacement.Params(), Context("place"))["poses"]
    assert 1.0 < out["body_scale"] < 1.2                       # the person is 8 % taller than the subject
    assert {"placement_shift", "placement_sigma", "placement_frame_scale"} <= set(out)
    assert _depth_error(far, scene) > 0.2
    assert _depth_error(out, scene) < 0.4 * _depth_error(far, scene)
    refined = NelderMeadRefiner().run(dict(inputs, poses=out), NelderMeadRefiner.Params(maxfev=20),
                                      Context("r"))["poses"]
    assert refined["body_scale"] == out["body_scale"]


def test_without_a_background_the_poses_pass_with_a_warning(walking):
    scene, inputs = walking
    ctx = Context("place")
    ins = {k: inputs[k] for k in ("scene", "registration", "poses", "motion_model")}
    ins["background"] = {"frames": np.zeros(0), "enabled": False}
    out = GroundContactPlacement().run(ins, GroundContactPlacement.Params(), ctx)["poses"]
    assert out["body_scale"] == 1.0 and "placement_shift" not in out
    assert [d.code for d in ctx.diagnostics] == ["placement_skipped"]


def test_candidate_chains_are_placed_by_their_own_ground_contact(walking):
    """A rival chain on other detections, off the other way (here 35 cm nearer, the kept chain 25 cm
    farther), is not moved by the kept chain's shift (which would put it about 60 cm off) but by its own
    contact; a chain on the kept detections (``mirror``) takes the kept chain's shift."""
    scene, inputs = walking
    far = _pushed_away(inputs, scene, 0.25)
    near = _pushed_away(inputs, scene, -0.35)
    far["candidates"] = {"mirror": dict(far), "shifted": near}
    ins = {k: inputs[k] for k in ("scene", "registration", "motion_model", "background")}
    ins["poses"] = far
    out = GroundContactPlacement().run(ins, GroundContactPlacement.Params(), Context("place"))["poses"]
    cand = out["candidates"]["shifted"]
    assert cand["body_scale"] == out["body_scale"]
    assert _depth_error(near, scene) > 0.25
    assert _depth_error(cand, scene) < 0.35 * _depth_error(near, scene)
    assert _depth_error(cand, scene) < _depth_error(out, scene) + 0.04    # as well placed as the kept chain
    np.testing.assert_allclose(out["candidates"]["mirror"]["root_pos"], out["root_pos"], atol=1e-9)
    # each chain carries its shift's uncertainty: mirror the kept chain's, shifted its own where it placed
    np.testing.assert_array_equal(out["candidates"]["mirror"]["placement_sigma"], out["placement_sigma"])
    sig = np.asarray(cand["placement_sigma"])
    assert sig.shape == np.shape(out["placement_sigma"]) and np.isfinite(sig).any()
    assert not np.array_equal(sig, out["placement_sigma"])
