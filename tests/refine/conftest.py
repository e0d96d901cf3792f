"""Synthetic scenes shared by the refine tests (built once per session; they need ../shared)."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def walking_scene(cmu_dir):
    from keypose_flow.scenes.synth import SynthConfig, synthesize
    return synthesize(SynthConfig(activity="walking", camera="follow", n_frames=70, seed=3,
                                  mocap_dir=str(cmu_dir))).artefact()


@pytest.fixture(scope="session")
def golf_scene(cmu_dir):
    from keypose_flow.scenes.synth import SynthConfig, synthesize
    return synthesize(SynthConfig(activity="golf", seed=3, mocap_dir=str(cmu_dir))).artefact()


@pytest.fixture(scope="session")
def oracle_refiner_inputs(walking_scene):
    """The walking refiner's inputs on :func:`walking_scene`: registration and a noisy key track from the
    ground truth (``refine.oracle``), the interpolated initial poses, the mosaic background and the part
    histograms — ``{input name: artefact}`` for ``refiner/nelder_mead``. Built once; the tests only read it."""
    from keypose_flow.engine.stage import Context
    from keypose_flow.motion_model import load_shipped
    from keypose_flow.refine.oracle import registration_from_groundtruth, track_from_groundtruth
    from keypose_flow_plugins.appearance.part_histograms import PartHistograms
    from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
    from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer

    model = load_shipped("walking")
    mm = model.to_artefact()
    gt = walking_scene["groundtruth"]
    reg = registration_from_groundtruth(gt, static=False)
    track = track_from_groundtruth(gt, model.key_names, model.train_coeffs, rng=0, position_noise=0.05,
                                   heading_noise=0.1, alpha_noise=0.3, eigenvalues=model.eigenvalues)
    init = InterpolateInitializer().run({"track": track, "motion_model": mm, "registration": reg},
                                        InterpolateInitializer.Params(), Context("i"))["poses"]
    bg = HomographyMosaicBackground().run({"scene": walking_scene, "registration": reg},
                                          HomographyMosaicBackground.Params(), Context("b"))["background"]
    app = PartHistograms().run({"scene": walking_scene, "registration": reg, "poses": init, "track": track},
                               PartHistograms.Params(), Context("a"))["appearance"]
    return dict(scene=walking_scene, registration=reg, track=track, motion_model=mm, poses=init,
                background=bg, appearance=app)
