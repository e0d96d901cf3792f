"""source/video and source/synthetic run directly (no engine runner needed)."""
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.engine.stage import Context
from keypose_flow.scenes.bundle import BundleError
from keypose_flow_plugins.source.synthetic import SyntheticSource
from keypose_flow_plugins.source.video import VideoSource

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow  # ~7 s
def test_synthetic_then_video_source(cmu_dir, tmp_path):
    S = SyntheticSource
    p = S.Params(activity="walking", driver="trial", trial="07_03", mocap_dir=str(cmu_dir), n_frames=8,
                 camera="pan", path="straight", seed=3)
    ctx = Context("synth", seed=3)
    art = S().run({}, p, ctx)["scene"]
    assert art["frames"].shape == (8, 240, 320, 3)
    assert not [d for d in ctx.diagnostics if d.code == "not_test_trial"]
    files = S().source_files(p)
    assert any(f.endswith("07_03.amc") for f in files) and any(f.endswith("07.asf") for f in files)
    # a training trial drives it: the stage warns that it is not for evaluation
    ctx2 = Context("synth")
    S().run({}, S.Params(activity="walking", driver="trial", trial="07_01", mocap_dir=str(cmu_dir),
                         n_frames=6, n_distractors=0), ctx2)
    assert [d.code for d in ctx2.diagnostics] == ["not_test_trial"]

    from keypose_flow.scenes.synth import SynthConfig, synthesize
    scene = synthesize(SynthConfig(activity="walking", trial="07_03", mocap_dir=str(cmu_dir), n_frames=8,
                                   camera="pan", path="straight", seed=3))
    scene.write(tmp_path / "b")
    V = VideoSource
    out = V().run({}, V.Params(bundle=str(tmp_path / "b"), fit_person_px=0), Context("video"))["scene"]
    np.testing.assert_array_equal(out["frames"], art["frames"])
    np.testing.assert_allclose(out["H_ground_ref"], art["H_ground_ref"], rtol=1e-7)
    assert set(V().source_files(V.Params(bundle=str(tmp_path / "b")))) == {
        str(tmp_path / "b" / "camera.yaml"), str(tmp_path / "b" / "frames"), str(tmp_path / "b" / "groundtruth.h5")}


def test_video_source_errors():
    V = VideoSource
    with pytest.raises(ValueError, match="bundle"):
        V().run({}, V.Params(), Context("v"))
    with pytest.raises(BundleError, match="not found"):
        V().run({}, V.Params(bundle="/nonexistent/bundle"), Context("v"))


def test_golf_example_camera_yaml(golf_video):
    V = VideoSource
    p = V.Params(bundle=str(ROOT / "examples" / "golfdb_swing"), video=str(golf_video), stop=4, fit_person_px=0)
    out = V().run({}, p, Context("golf"))["scene"]
    assert out["frames"].shape == (4, 492, 354, 3) and out["fps"] == pytest.approx(29.97)
    assert out["static_camera"] and "groundtruth" not in out
    from keypose_flow.camera import apply_homography
    # the ground origin lies between the golfer's feet (hand-marked at about (163, 446))
    u, v = apply_homography(out["H_ground_ref"], np.zeros((1, 2)))[0]
    assert abs(u - 163) < 3 and abs(v - 446) < 3
    half = V().run({}, V.Params(bundle=p.bundle, video=p.video, stop=2, scale=0.5), Context("g"))["scene"]
    assert half["frames"].shape == (2, 246, 177, 3) and half["K"][0, 0] == pytest.approx(350)
