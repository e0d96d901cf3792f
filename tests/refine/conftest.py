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
