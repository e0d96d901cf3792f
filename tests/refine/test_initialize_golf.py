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
    # before the address the golfer holds it, at the same place
    np.testing.assert_allclose(out["root_pos"][:30, :2], under_root[0][None].repeat(30, 0), atol=1e-6)
