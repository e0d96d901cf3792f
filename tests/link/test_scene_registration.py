"""Registration of a keypose_flow.scenes walking scene (textured ground, boxes, walls, distractors, lighting
drift, noise, blur, JPEG; a camera that follows the walker around a circle)."""
import numpy as np
import pytest

from keypose_flow.artefacts import Hypotheses
from keypose_flow.engine.stage import Context

pytestmark = pytest.mark.slow  # ~15 s: a rendered scene and the homography chain on it

synth = pytest.importorskip("keypose_flow.scenes.synth")


@pytest.fixture(scope="module")
def scene():
    cfg = synth.SynthConfig(activity="walking", driver="model", n_frames=150, width=320, height=240,
                            path="circle", camera="follow", seed=1)
    return synth.synthesize(cfg).artefact()


def test_homography_chain_stage_on_scene(scene):
    from keypose_flow_plugins.registration.homography_chain import HomographyChain
    from keypose_flow.registration import ground_to_image_error

    gt = scene["groundtruth"]
    b = gt["person_box"]
    n = len(b)
    hyp = Hypotheses(frame=np.arange(n), u=0.5 * (b[:, 0] + b[:, 2]), v=b[:, 3], scale=np.zeros(n, int),
                     height_px=b[:, 3] - b[:, 1], view=np.zeros(n, int), view_angle=np.zeros(n), key=np.zeros(n, int),
                     score=np.ones(n), distance=np.ones(n), alpha=np.zeros((n, 5)), template=np.zeros(n, int),
                     n_frames=n, key_names=np.array(["left_front"])).to_artefact()   # the true person boxes
    st = HomographyChain()
    ctx = Context("registration")
    art = st.run({"scene": scene, "hypotheses": hyp}, st.Params(), ctx)["registration"]
    T = len(scene["frames"])
    assert art["H_ground"].shape == (T, 3, 3) and art["H_pair"].shape == (T, 3, 3)
    assert art["inliers"].shape == (T,) and art["valid"].dtype == bool and art["static"] is False
    err = ground_to_image_error(art["H_ground"], gt["H_ground"], gt["root_pos"][:, None, :2])[:, 0]
    assert err[-1] < 2.0 and err.mean() < 1.5, (err[-1], err.mean())


def test_static_stage_warns_on_moving_camera(scene):
    from keypose_flow_plugins.registration.static import StaticRegistration

    st = StaticRegistration()
    ctx = Context("registration")
    art = st.run({"scene": scene}, st.Params(), ctx)["registration"]
    assert art["H_ground"].shape[0] == len(scene["frames"])
    assert [d.code for d in ctx.diagnostics] == ["moving_camera"]
