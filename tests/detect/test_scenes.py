"""Key postures on short synthetic scenes driven by held-out trials (moving camera, clutter,
distractors, noise): recall among the top 5 per frame. The full evaluation (12 scenes, both
weightings) is ``python benchmarks/detect.py --recall``; docs/detect.md has its numbers."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.detect.detector import DetectorConfig, detect
from keypose_flow.detect.scoring import keypose_recall
from keypose_flow.detect.templates import BankConfig, build_bank
from keypose_flow.motion_model import load_shipped

EIGHT = tuple(np.deg2rad([-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0]).tolist())


def _scene(activity, **kw):
    from keypose_flow.scenes.synth import SynthConfig, synthesize
    return synthesize(SynthConfig(activity=activity, **kw))


@pytest.mark.slow  # detection on rendered scenes (~25 s together)
@pytest.mark.parametrize("weights", ["template", "uniform"])
def test_walking_key_postures_found_with_a_following_camera(cmu_dir, weights):
    sc = _scene("walking", trial="07_03", camera="follow", n_frames=70, seed=0,
                mocap_dir=str(cmu_dir))
    bank = build_bank(load_shipped("walking"), standard_body(),
                      BankConfig(n_samples=2, n_variations=3), 0).with_weights(weights)
    hyp = detect(sc.frames, bank, DetectorConfig())
    r = keypose_recall(hyp, sc.groundtruth, sc.config.fps, top_k=5)
    assert r.n_true >= 2
    assert r.recall == 1.0, r.as_dict()


@pytest.mark.slow  # detection on rendered scenes (~25 s together)
def test_golf_key_postures_found_face_on(cmu_dir):
    """At least two of the three key postures of 64_08 face on are found (top and finish); the address is
    marginal since 85b923a (the golf model spans the stand and the relaxed finish): found on the machine
    of 2026-12-18f (AMD EPYC, AVX2; a6c32a4 and later: recall 3/3), missed on the machine of 2026-12-18e
    (2/3) with the same code. It was a strict xfail; the floating-point environment decides it, so the
    test asserts what holds on both."""
    sc = _scene("golf", trial="64_08", camera="static", seed=0, mocap_dir=str(cmu_dir))
    bank = build_bank(load_shipped("golf"), standard_body(),
                      BankConfig(n_samples=2, n_variations=3, views="eight"), 0)
    hyp = detect(sc.frames, bank, DetectorConfig())
    r = keypose_recall(hyp, sc.groundtruth, sc.config.fps, top_k=5)
    assert r.n_true == 3
    assert r.n_found >= 2, r.as_dict()
