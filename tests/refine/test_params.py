"""The refine / registration stages' parameters are their core configs: one declaration, one default."""
import dataclasses

import pytest

from keypose_flow.refine.diagnostics import DiagnosticSettings
from keypose_flow.refine.nelder_mead import NelderMeadOptions
from keypose_flow.refine.particle import ParticleOptions
from keypose_flow.refine.windows import RefineSettings
from keypose_flow.registration import ChainParams
from keypose_flow.refine.chains import CandidateSettings, ChainSettings
from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner
from keypose_flow_plugins.refiner.particle import ParticleRefiner
from keypose_flow_plugins.registration.homography_chain import HomographyChain


def own_fields(cls):
    """Fields whose declaration is in ``cls`` itself (not inherited)."""
    return set(cls.__dict__.get("__annotations__", {}))


@pytest.mark.parametrize("stage,options", [(NelderMeadRefiner, NelderMeadOptions),
                                           (ParticleRefiner, ParticleOptions)])
def test_refiner_params_are_the_core_configs(stage, options):
    P = stage.Params
    assert not own_fields(P)
    core = [f for c in (options, RefineSettings, DiagnosticSettings, ChainSettings) for f in dataclasses.fields(c)]
    assert [f.name for f in dataclasses.fields(P)] == [f.name for f in core]
    assert dataclasses.asdict(P()) == {f.name: f.default for f in core}
    assert issubclass(P, options) and issubclass(P, RefineSettings)


def test_registration_params_add_only_the_boxes_and_the_working_frames():
    P = HomographyChain.Params
    own = {"boxes_per_frame", "mask_person_track", "resolution", "max_side_px"}
    assert own_fields(P) == own
    assert issubclass(P, ChainParams)
    assert {k: v for k, v in dataclasses.asdict(P()).items() if k not in own} == \
        dataclasses.asdict(ChainParams())


def test_initializer_params_are_the_core_settings():
    from keypose_flow.refine.initialize import InitSettings, phase_advances
    from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer
    import inspect
    P = InterpolateInitializer.Params
    assert not own_fields(P) and issubclass(P, InitSettings) and issubclass(P, CandidateSettings)
    assert dataclasses.asdict(P()) == {**dataclasses.asdict(InitSettings()), **dataclasses.asdict(CandidateSettings())}
    # the core function's default is the config's, not a second copy
    assert inspect.signature(phase_advances).parameters["max_extra_cycles"].default == InitSettings().max_extra_cycles


def test_appearance_and_background_params_build_on_the_core_settings():
    from keypose_flow.refine.appearance import AppearanceSettings
    from keypose_flow.refine.labels import PersonMaskSettings
    from keypose_flow_plugins.appearance.part_histograms import PartHistograms
    from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
    from keypose_flow_plugins.background.static_median import StaticMedianBackground
    assert not own_fields(PartHistograms.Params) and issubclass(PartHistograms.Params, AppearanceSettings)
    for stage in (StaticMedianBackground, HomographyMosaicBackground):
        P = stage.Params
        assert issubclass(P, PersonMaskSettings)
        assert not own_fields(P) & {f.name for f in dataclasses.fields(PersonMaskSettings)}
