"""initializer/interpolate on golf: the placed model's root passes over the detections (weight shift)."""
import numpy as np

from keypose_flow.artefacts import Registration
from keypose_flow.engine.stage import Context
from keypose_flow.refine.oracle import track_artefact
from keypose_flow.motion_model import load_shipped
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer


def test_golf_root_passes_over_the_detections():
    model = load_shipped("golf")
    alpha = model.train_coeffs[0]
    ref, heading = np.array([1.0, 2.0]), 0.4                  # the model's ground reference point
    frames = np.array([30, 52, 80])
    key = np.array([model.key_names.index(k) for k in ("address", "top", "finish")])
    mu = np.asarray(model.key_phases, float)[key]
    J = model.joints(mu, np.repeat(alpha[None], 3, 0), np.repeat(ref[None], 3, 0), np.full(3, heading))
    under_root = np.asarray(J)[:, 0, :2]                       # what the detector reports
    assert np.linalg.norm(under_root - ref, axis=1).max() > 0.1   # the golfer's weight shift
    track = track_artefact(frames, under_root, np.full(3, heading), np.repeat(alpha[None], 3, 0), key,
                           frame_heading=np.full(3, heading))
    out = InterpolateInitializer().run({"track": track, "motion_model": model.to_artefact(),
                                        "registration": Registration.static_camera(100, np.eye(3)).to_artefact()},
                                       InterpolateInitializer.Params(), Context("init"))["poses"]
    np.testing.assert_allclose(out["root_pos"][frames, :2], under_root, atol=1e-6)
    # before the address the golfer stands (the model's stand: the root moves a few millimetres)
    assert np.linalg.norm(out["root_pos"][:30, :2] - under_root[0], axis=1).max() < 0.02
    # every frame has a pose: interpolated between the detections, the stand and follow-through
    # extrapolated at the swing's rate, then the model's end poses held
    assert out["valid"].all()
    kind = out["frame_kind"]
    assert np.all(kind[30:81] == 1)
    rate = (80 - 30) / (mu[2] - mu[0])                          # frames per unit of phase
    n_lead, n_follow = int(np.floor(mu[0] * rate)), int(np.floor((1 - mu[2]) * rate))
    assert np.all(kind[30 - n_lead:30] == 3) and np.all(kind[:30 - n_lead - 1] == 2)
    assert np.all(kind[81:81 + n_follow - 1] == 3) and np.all(kind[80 + n_follow + 1:] == 2)
    np.testing.assert_allclose(out["phase"][30 - 10], mu[0] - 10 / rate)
    np.testing.assert_allclose(out["phase"][80 + 10], mu[2] + 10 / rate)
    assert out["phase"][0] == 0.0 and out["phase"][-1] == min(mu[2] + 19 / rate, 1.0)
